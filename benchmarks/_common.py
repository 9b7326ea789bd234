"""Shared bits of the benchmark scripts: where the real data is, and writing the results."""

from __future__ import annotations

import json
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench-out"


def shared_data() -> Path:
    """The real data set: TROPHA_TEST_DATA or ../shared/data beside the project."""
    env = os.environ.get("TROPHA_TEST_DATA")
    return Path(env) if env else ROOT.parent / "shared" / "data"


def write_results(area: str, results: dict) -> Path:
    """Write ``bench-out/<area>.json`` and return its path."""
    OUT.mkdir(exist_ok=True)
    path = OUT / f"{area}.json"
    path.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    return path


def prepare_world(folder: Path) -> Path:
    """A simulated world in ``folder`` by ``tropha sim prepare`` (as a user makes one)."""
    from tropha_cli.cli import main as tropha

    try:
        tropha(["sim", "prepare", str(folder)])
    except SystemExit as done:
        assert not done.code, f"tropha sim prepare {folder} failed"
    return folder
