"""Evaluation on rendered queries: the truth of each outcome, tracking over gaps, the timing."""

from __future__ import annotations

import itertools
from pathlib import Path

import cv2
import pytest

from tropha_cli.bank.evaluate import EvalConfig, LabelledImage, evaluate, summarise
from tropha_cli.bank.store import load_bank
from tropha_cli.sim.world.demo import demo_robots, write_sequence


def _queries(tmp_path: Path) -> list[LabelledImage]:
    robots = demo_robots()
    wanted = [(0, 0.0), (0, 45.0), (0, 90.0), (3, 135.0), (3, 100.0)]
    queries = []
    for i, (robot, angle) in enumerate(wanted):
        (path,) = write_sequence(tmp_path / str(i), robots[robot], angle, 0.0, 1)
        queries.append(LabelledImage(robot, angle, cv2.imread(str(path)), str(path)))
    return queries


def test_outcomes_timing_and_tracking_over_missing_images(
    demo_bank_file: Path, tmp_path: Path
) -> None:
    bank = load_bank(demo_bank_file)
    ticks = itertools.count()
    clock = lambda: next(ticks) * 0.010  # noqa: E731 - each query spans one tick: 10 ms
    outcomes = evaluate(bank, _queries(tmp_path), EvalConfig(max_steps=3), clock=clock)
    by_key = {(o.robot_true, o.angle_deg): o for o in outcomes}

    twin = by_key[("R1", 0.0)]  # R1 from its right side looks like R2: tracking settles it
    assert (twin.view_true_deg, twin.on_grid) == (0.0, True)
    assert twin.track_correct and twin.track_robot == "R1"
    assert twin.track_view_deg == 45.0 * (twin.track_steps - 1)

    off_grid = by_key[("R4", 100.0)]  # nearest bank viewpoint 90; the images at 145, 190 are absent
    assert (off_grid.view_true_deg, off_grid.on_grid) == (90.0, False)
    assert off_grid.single_robot == "R4"
    assert all(o.query_ms == pytest.approx(10.0) for o in outcomes)

    figures = summarise(outcomes, len(bank.entries))
    assert figures["queries"] == 5 and figures["bank_images"] == 32
    assert figures["timing"] == {
        "query_ms_median": pytest.approx(10.0),
        "query_ms_p95": pytest.approx(10.0),
    }
    assert figures["single_view"]["type_accuracy"] == pytest.approx(
        sum(o.type_correct for o in outcomes) / 5
    )
    on_grid = [o for o in outcomes if o.on_grid]
    assert len(on_grid) == 4
    assert figures["tracking"]["on_grid_accuracy"] == pytest.approx(
        sum(o.track_correct for o in on_grid) / 4
    )
