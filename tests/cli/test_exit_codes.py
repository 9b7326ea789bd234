"""Every exit code the README's table lists, produced by a real command (and no code it lacks)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from cli_runner import run_main

ROOT = Path(__file__).resolve().parents[2]


def readme_codes() -> dict[int, str]:
    """The README's table of exit codes: code -> meaning."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Exit codes") :]
    section = section[: section.find("\n## ", 1) if "\n## " in section[1:] else len(section)]
    return {
        int(code): meaning for code, meaning in re.findall(r"^\| (\d+) \| (.+?) \|$", section, re.M)
    }


def test_the_table_is_there() -> None:
    assert set(readme_codes()) == {0, 2, 3, 4, 5, 130}


@pytest.fixture
def commands(sim_world: Path, tmp_path: Path) -> dict[int, list[str]]:
    """One command line for each code."""
    return {
        0: ["rig", "charger", "--rig", "sim", "--dry-run"],
        2: ["dock", "--sim", str(sim_world), "--start-distance", "2:1"],  # a bad value
        3: ["dock", "--live", "--profile", str(tmp_path / "missing.toml")],  # a missing file
        4: [
            "base",
            "status",
            "--profile",
            str(ROOT / "rigs" / "base-sim.toml"),
            "--port",
            str(tmp_path / "no-such-port"),
        ],  # fmt: skip
        5: ["dock", "--sim", str(sim_world), "--robot", "X1"],  # X1 is in no bank: not recognised
        130: [
            "marker",
            "pose",
            "x.png",
            "--camera-file",
            "c.yaml",
            "--marker",
            "chessboard:7x6:20",
        ],
    }


def test_every_code_of_the_table_is_what_its_command_exits_with(
    commands: dict[int, list[str]], monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    table = readme_codes()
    assert set(commands) == set(table)  # a code added to the table needs a command here

    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt  # Ctrl-C (a real SIGINT: tests/cli/test_interrupt.py)

    for code, args in sorted(commands.items()):
        with monkeypatch.context() as patch:
            if code == 130:
                patch.setattr("tropha_cli.vision.camera_file.load_camera_file", interrupted)
            got, _, err = run_main(args, capsys)
        assert got == code, (code, table[code], err)
        assert "Traceback" not in err
        if code:
            assert err.startswith("Error: ") or "\nError: " in err, (code, err)
