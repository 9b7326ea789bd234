"""Every console example in the README and under docs/ runs, and prints what the page says.

The examples are found by sybil's Markdown code-block parser (```console blocks); each is run
by ``transcripts.run_block``. Pages use the demo world ``make demo`` prepares: it is prepared
here if missing, as a fresh clone's ``make test`` has none.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from sybil import Sybil
from sybil.parsers.markdown import CodeBlockParser
from transcripts import ROOT, matches, run_block, steps

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _evaluate(example) -> None:
    run_block(example.parsed, f"{Path(example.path).name}:{example.line}")


SYBIL = Sybil(parsers=[CodeBlockParser("console", _evaluate)], path=str(ROOT))


def _examples():
    for page in PAGES:
        for example in SYBIL.parse(page):
            yield pytest.param(example, id=f"{page.name}:{example.line}")


@pytest.fixture(scope="module")
def demo_world(sim_world: Path) -> Iterator[Path]:
    """out/demo/world as make demo leaves it: without one (a fresh clone's make test), the
    session's prepared world stands in (the same `tropha sim prepare`, done once)."""
    world = ROOT / "out" / "demo" / "world"
    if not (world / "world.toml").is_file():
        if world.is_symlink():
            world.unlink()  # a link to an earlier session's world, gone now
        if world.exists():
            subprocess.run(
                [sys.executable, "-m", "tropha_cli", "sim", "prepare", str(world)], cwd=ROOT,
                check=True, stdout=subprocess.DEVNULL,
            )  # fmt: skip
        else:
            world.parent.mkdir(parents=True, exist_ok=True)
            world.symlink_to(sim_world, target_is_directory=True)
            yield world
            world.unlink()  # make demo prepares a world of its own there
            return
    yield world


@pytest.mark.parametrize("example", list(_examples()))
def test_the_example_prints_what_the_page_says(example, demo_world: Path) -> None:
    example.evaluate()


def test_the_pages_have_examples_and_they_run_as_pasted() -> None:
    found = {page.name: len(list(SYBIL.parse(page))) for page in PAGES}
    assert found["README.md"] >= 3  # bank build, dock --replay, rig sweep
    for page in PAGES:
        text = page.read_text()
        assert "-o docs/" not in text, f"{page.name}: an example writes over a tracked file"
        for example in SYBIL.parse(page):
            for step in steps(example.parsed):
                # Pasted after `make demo`, tropha is not on PATH: the examples say where it is.
                assert not step.command.startswith("tropha "), (page.name, step.command)


def test_the_wildcards_match_what_they_should() -> None:
    assert matches(["a ... b", "...", "end"], ["a 1.2 s b", "x", "y", "end"])
    assert matches(["...", "end"], ["end"])
    assert not matches(["a ... b"], ["a 1.2 s c"])
    assert not matches(["one"], ["one", "two"])
