"""The bank figures on the real COIL-100 images, on unseen views only (objects 2..50).

Bank: views of objects 2..50 at 0, 45, ..., 315 (390 images). Queries: views at 5-degree steps that
are not bank images; tracking fuses the views 45 degrees on as the docking procedure does (up to a
full turn, DoB 1.8 after at least two images). The full protocol
(3108 queries) takes minutes: its figures are measured by benchmarks/bench_bank.py and in the
README. Here, to stay within CI time, every third object (2, 5, ..., 50: 17 objects, whole orbits,
so tracking has its next views), with bounds a little below what that subset measured. Speed is
measured by the benchmark, not asserted here.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from tropha_cli.bank.evaluate import (
    EvalConfig,
    LabelledImage,
    evaluate,
    split_bank_images,
    summarise,
)
from tropha_cli.bank.model import Bank
from tropha_cli.bank.source import find_images, read_image
from tropha_cli.bank.store import load_bank
from tropha_cli.cli import tropha
from tropha_cli.estimate.grid_filter import motion_kernel

pytestmark = pytest.mark.realdata
PATTERN = "obj{robot}__{angle}.png"
EVERY_5_DEG = [float(a) for a in range(0, 360, 5)]
KERNEL_10_DEG = tuple(motion_kernel(10.0, 45.0))  # the CLI's default --motion-error-deg
# Measured on this subset (side odds 19, the shortlist verified by USAC, the viewpoint over the
# estimate's side): single view type 0.992, nearest view 0.843; tracking type 1.000, type +
# nearest view 0.951, near-grid 1.000, view error median 3.1 deg, p95 15.9 deg, 3.62 images per
# track (the best state's own viewpoint: median 3.3, p95 16.6; with classic RANSAC and no
# side odds: 0.999, 0.948, 0.996, 3.4, 17.1, 3.09 images; accepting on the degree of belief
# alone, with the fixed homography weight: 0.998, 0.944, 0.996, 4.0, 20.4; before the second
# view: 0.999, 0.910, 0.970, 5.4, 25.2).
SUBSET = {
    "single_type": 0.99,
    "single_view": 0.83,
    "track_type": 0.998,
    "track_view": 0.94,
    "near_grid": 0.995,
    "track_err_median": 4.5,
    # The tail is near-symmetric objects, whose estimate a few inliers more or less move by
    # tens of degrees (and classic RANSAC drew from one global random stream, so the order of
    # the queries moved it): a regression bound only.
    "track_err_p95": 30.0,
    # Tracks whose images agreed on the viewpoint (within 10 deg): 0.898 of them, p95 9.6 deg.
    "settled_fraction": 0.85,
    "settled_err_p95": 13.0,
}


def _queries(bank: Bank, coil: Path, objects: set[str]) -> tuple[list[LabelledImage], int]:
    images = [im for im in find_images(coil, PATTERN, EVERY_5_DEG) if im.robot in objects]
    labelled = [
        LabelledImage(
            bank.robot_index(im.robot) or 0, im.angle_deg, read_image(im.path), str(im.path)
        )
        for im in images
    ]
    queries, bank_images = split_bank_images(bank, labelled, coil)
    return queries, len(bank_images)


def test_bank_holds_every_available_view(coil_bank: Path) -> None:
    bank = load_bank(coil_bank)
    assert bank.n_robots == 49 and bank.n_views == 8
    assert len(bank.entries) == 390  # obj23 at 45 and obj32 at 135 are missing from the source copy


def test_the_cli_leaves_out_the_bank_images(coil_bank: Path, coil: Path, tmp_path: Path) -> None:
    """One object through the CLI (links to its images): its 8 bank views are left out."""
    for image in coil.glob("obj7__*.png"):
        (tmp_path / image.name).symlink_to(image)
    args = ["bank", "eval", str(coil_bank), str(tmp_path), "--pattern", PATTERN]
    result = CliRunner().invoke(
        tropha, [*args, "--angles", "0:360:5", "--max-steps", "1", "--json"], catch_exceptions=False
    )
    assert result.exit_code == 0, result.output
    figures = json.loads(result.stdout)
    assert (figures["queries"], figures["excluded_bank_images"]) == (64, 8)
    assert figures["tracking"]["on_grid_accuracy"] is None  # no query is at a bank viewpoint
    assert figures["single_view"]["view_error_deg_median"] < 15.0


def test_accuracy_and_viewpoint_figures_on_unseen_views(coil_bank: Path, coil: Path) -> None:
    bank = load_bank(coil_bank)
    objects = {str(n) for n in range(2, 51, 3)}
    queries, excluded = _queries(bank, coil, objects)
    # The source copy lacks obj23 at 45 and obj32 at 135 (bank views) and 6 other views.
    assert excluded == 17 * 8 - 2
    assert len(queries) == 17 * 64 - 6
    figures = summarise(
        evaluate(bank, queries, EvalConfig(kernel=KERNEL_10_DEG), clock=time.perf_counter),
        len(bank.entries),
        excluded,
    )
    single, tracking = figures["single_view"], figures["tracking"]
    print(json.dumps(figures, indent=1))  # shown when an assertion fails
    assert single["type_accuracy"] >= SUBSET["single_type"]
    assert single["view_accuracy"] >= SUBSET["single_view"]
    assert tracking["type_accuracy"] >= SUBSET["track_type"]
    assert tracking["accuracy"] >= SUBSET["track_view"]
    assert tracking["near_grid_accuracy"] >= SUBSET["near_grid"]
    # The nearest bank view is 15 deg off at the median (25 at p95) on this subset.
    assert tracking["mean_steps"] > 2.0  # every accepted track saw at least two images
    assert tracking["view_error_deg_median"] <= SUBSET["track_err_median"]
    assert tracking["view_error_deg_p95"] <= SUBSET["track_err_p95"]
    settled = tracking["settled"]
    assert settled["fraction"] >= SUBSET["settled_fraction"]
    assert settled["view_error_deg_p95"] <= SUBSET["settled_err_p95"]
    assert settled["view_error_deg_p95"] < tracking["view_error_deg_p95"]  # the spread tells


def test_shortlist_loses_no_accuracy_against_verifying_every_image(
    coil_bank: Path, coil: Path
) -> None:
    """On a sample of the unseen views (the full comparison is the benchmark), fast >= exhaustive."""
    bank = load_bank(coil_bank)
    queries, _ = _queries(bank, coil, {r.name for r in bank.robots})
    sample = queries[::72]
    clock = time.perf_counter
    fast = summarise(evaluate(bank, sample, EvalConfig(max_steps=1), clock=clock), 390)
    full = summarise(
        evaluate(bank, sample, EvalConfig(max_steps=1, exhaustive=True), clock=clock), 390
    )
    assert fast["single_view"]["view_accuracy"] >= full["single_view"]["view_accuracy"]
    assert fast["single_view"]["type_accuracy"] >= full["single_view"]["type_accuracy"]
