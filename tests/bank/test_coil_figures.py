"""The figures of the bank issue on the real COIL-100 images (objects 2..50).

Bank: views at 0, 45, ..., 315; queries: every view at a multiple of 15 degrees. The targets are
the issue's: single view type >= 0.95 and type+view >= 0.88; tracking (max 3 steps of 45 deg,
DoB 1.8) >= 0.96 and >= 0.995 on bank viewpoints. Build and load times and the speed-up over the
per-image baseline are measured by benchmarks/bench_bank.py, not asserted here.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from tropha_cli.bank.evaluate import EvalConfig, LabelledImage, evaluate, summarise
from tropha_cli.bank.source import find_images, read_image
from tropha_cli.bank.store import load_bank
from tropha_cli.cli import tropha

pytestmark = pytest.mark.realdata
PATTERN = "obj{robot}__{angle}.png"


@pytest.fixture(scope="module")
def coil(real_data: Path) -> Path:
    return real_data / "coil-100"


@pytest.fixture(scope="module")
def coil_bank(coil: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("coil") / "coil.bank"
    result = CliRunner().invoke(
        tropha,
        ["bank", "build", str(coil), "--pattern", PATTERN, "--angles", "0:360:45", "-o", str(out)],
        catch_exceptions=False,
    )
    assert result.exit_code == 0, result.output
    return out


def test_bank_holds_every_available_view(coil_bank: Path) -> None:
    bank = load_bank(coil_bank)
    assert bank.n_robots == 49 and bank.n_views == 8
    assert len(bank.entries) == 390  # obj23 at 45 and obj32 at 135 are missing from the source copy


def test_accuracy_figures(coil_bank: Path, coil: Path) -> None:
    result = CliRunner().invoke(
        tropha,
        [
            "bank",
            "eval",
            str(coil_bank),
            str(coil),
            "--pattern",
            PATTERN,
            "--angles",
            "0:360:15",
            "--json",
        ],
        catch_exceptions=False,
    )
    assert result.exit_code == 0, result.output
    figures = json.loads(result.stdout)
    assert figures["bank_images"] == 390
    assert figures["queries"] == 49 * 24 - 10  # the source copy lacks 10 of these views
    assert figures["single_view"]["type_accuracy"] >= 0.95
    assert figures["single_view"]["view_accuracy"] >= 0.88
    assert figures["tracking"]["accuracy"] >= 0.96
    assert figures["tracking"]["on_grid_accuracy"] >= 0.995


def test_shortlist_loses_no_accuracy_against_verifying_every_image(
    coil_bank: Path, coil: Path
) -> None:
    """On a sample of the queries (the full comparison is the benchmark), fast >= exhaustive."""
    bank = load_bank(coil_bank)
    images = find_images(coil, PATTERN, [float(a) for a in range(0, 360, 15)])[::12]
    queries = [
        LabelledImage(bank.robot_index(im.robot), im.angle_deg, read_image(im.path), str(im.path))
        for im in images
        if bank.robot_index(im.robot) is not None
    ]
    clock = time.perf_counter
    fast = summarise(
        evaluate(bank, queries, EvalConfig(max_steps=1), clock=clock), len(bank.entries)
    )
    full = summarise(
        evaluate(bank, queries, EvalConfig(max_steps=1, exhaustive=True), clock=clock),
        len(bank.entries),
    )
    assert fast["single_view"]["view_accuracy"] >= full["single_view"]["view_accuracy"]
    assert fast["single_view"]["type_accuracy"] >= full["single_view"]["type_accuracy"]
