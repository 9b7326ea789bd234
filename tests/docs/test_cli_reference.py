"""docs/cli.md is what tropha's own --help says, command for command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def generated() -> str:
    """The page as the script writes it, in a fresh interpreter (click caches each command's
    help option by the first context that asked for it: in this process, another test's)."""
    done = subprocess.run(
        [sys.executable, "-m", "tropha_cli.cli.reference"], cwd=ROOT, capture_output=True,
        text=True, check=True,
    )  # fmt: skip
    return done.stdout


def test_the_committed_reference_is_the_generated_one() -> None:
    page = (ROOT / "docs" / "cli.md").read_text()
    assert page == generated(), (
        "docs/cli.md is out of date: run .venv/bin/python -m tropha_cli.cli.reference > docs/cli.md"
    )


def test_it_covers_every_command() -> None:
    page = generated()
    for command in ("tropha bank build", "tropha dock", "tropha rig sweep", "tropha rig charger",
                    "tropha sim prepare", "tropha calibrate"):  # fmt: skip
        assert f"## `{command}`" in page
    assert "--exact" in page and "--dry-run" in page and "-h, --help" in page
