"""docs/cli.md is what tropha's own --help says, command for command."""

from __future__ import annotations

from pathlib import Path

from tropha_cli.cli.reference import cli_reference

ROOT = Path(__file__).resolve().parents[2]


def test_the_committed_reference_is_the_generated_one() -> None:
    page = (ROOT / "docs" / "cli.md").read_text()
    assert page == cli_reference(), (
        "docs/cli.md is out of date: run .venv/bin/python -m tropha_cli.cli.reference > docs/cli.md"
    )


def test_it_covers_every_command() -> None:
    page = cli_reference()
    for command in ("tropha bank build", "tropha dock", "tropha rig sweep", "tropha rig charger",
                    "tropha sim prepare", "tropha calibrate"):  # fmt: skip
        assert f"## `{command}`" in page
    assert "--exact" in page and "--dry-run" in page
