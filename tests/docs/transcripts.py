"""Console transcripts in the README and docs/: run each command, compare what it printed.

A ```console block holds commands after ``$ `` (a line ending in a backslash goes on) and, under
each, what it prints (stdout and stderr as a terminal shows them). In the expected lines ``...``
alone matches any number of lines and ``...`` inside a line any text, so that wall times and
paths of the moment need not be spelled. A command must exit 0 unless its output shows an
``Error:`` line; then it must not. Commands run with bash in the project's folder, as pasted,
except that ``.venv/bin/`` means the environment running the tests (``make test-latest``'s is
``.venv-latest``: its tropha, with the newest libraries, must print the same).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ANY_LINES = "..."
PAGES_VENV_BIN = ".venv/bin/"


@dataclass(frozen=True)
class Step:
    command: str
    expected: list[str]


def steps(block: str) -> list[Step]:
    """The commands of a console block, each with the lines it should print."""
    out: list[Step] = []
    lines = block.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.startswith("$ "):
            raise ValueError(f"console block line {i + 1} is output with no command: {line!r}")
        command = line[2:]
        while command.endswith("\\") and i + 1 < len(lines):
            i += 1
            command = command[:-1] + "\n" + lines[i]
        i += 1
        expected = []
        while i < len(lines) and not lines[i].startswith("$ "):
            expected.append(lines[i].rstrip())
            i += 1
        out.append(Step(command, expected))
    return out


def _pattern(line: str) -> re.Pattern[str]:
    return re.compile(".*".join(re.escape(part) for part in line.split("...")) + r"\Z")


def matches(expected: list[str], actual: list[str]) -> bool:
    """Whether ``actual`` lines fit ``expected`` (with ``...`` wildcards), in order."""
    memo: dict[tuple[int, int], bool] = {}

    def fit(e: int, a: int) -> bool:
        key = (e, a)
        if key not in memo:
            if e == len(expected):
                memo[key] = a == len(actual)
            elif expected[e] == ANY_LINES:
                memo[key] = any(fit(e + 1, k) for k in range(a, len(actual) + 1))
            else:
                memo[key] = (
                    a < len(actual)
                    and bool(_pattern(expected[e]).match(actual[a]))
                    and fit(e + 1, a + 1)
                )
        return memo[key]

    return fit(0, 0)


def run_block(block: str, where: str) -> None:
    """Run every command of a console block; AssertionError naming the first that differs."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("TROPHA_")}
    env["COLUMNS"] = "100"
    here = os.path.relpath(Path(sys.executable).parent, ROOT) + "/"
    for step in steps(block):
        command = (
            step.command.replace(PAGES_VENV_BIN, here) if here != PAGES_VENV_BIN else step.command
        )
        done = subprocess.run(
            ["bash", "-c", command], cwd=ROOT, env=env, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, timeout=600,
        )  # fmt: skip
        actual = [line.rstrip() for line in done.stdout.splitlines()]
        failed = any(line.startswith("Error: ") for line in step.expected)
        assert (done.returncode != 0) == failed, (
            f"{where}: $ {step.command}\nexited {done.returncode}; it printed:\n{done.stdout}"
        )
        assert matches(step.expected, actual), (
            f"{where}: $ {step.command}\nexpected:\n"
            + "\n".join(step.expected)
            + "\nprinted:\n"
            + "\n".join(actual)
        )
