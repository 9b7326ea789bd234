"""Evaluation: the truth of each outcome on rendered queries, the figures against hand-worked values."""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from tropha_cli.bank.evaluate import (
    EvalConfig,
    LabelledImage,
    QueryOutcome,
    evaluate,
    split_bank_images,
    summarise,
)
from tropha_cli.bank.features import DetectorConfig, Features
from tropha_cli.bank.model import Bank, BankEntry, RobotInfo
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

    assert off_grid.single_view_est_deg != 90.0, "a continuous viewpoint, not the bank view"


def _outcome(**changes: object) -> QueryOutcome:
    right = [
        "type_correct",
        "view_correct",
        "track_accepted",
        "track_type_correct",
        "track_correct",
    ]
    base: dict = {
        **dict.fromkeys(right, True),
        **dict.fromkeys(["robot_true", "single_robot", "track_robot"], "A"),
        **dict.fromkeys(["view_true_deg", "single_view_deg", "track_view_deg"], 0.0),
        **dict.fromkeys(["single_view_error_deg", "track_view_error_deg"], 0.0),
        **dict.fromkeys(["angle_deg", "single_view_est_deg", "track_view_est_deg"], 10.0),
        **dict.fromkeys(["on_grid", "near_grid"], False),
        "source": "q.png",
        "single_dob": 2.0,
        "track_steps": 1,
        "track_view_spread_deg": 2.0,
        "track_view_settled": True,
        "query_ms": 10.0,
    }
    return QueryOutcome(**{**base, **changes})


def test_summary_figures_against_values_worked_out_by_hand() -> None:
    outcomes = [
        _outcome(single_view_error_deg=2.0, track_view_error_deg=1.0, near_grid=True, query_ms=4.0),
        _outcome(
            view_correct=False,
            single_view_error_deg=20.0,
            track_view_error_deg=3.0,
            track_view_spread_deg=9.0,
            track_view_settled=False,
        ),
        _outcome(
            type_correct=False,
            view_correct=False,
            single_view_error_deg=float("nan"),
            track_correct=False,
            track_view_error_deg=30.0,
            track_steps=3,
            near_grid=True,
            query_ms=40.0,
        ),
        _outcome(
            track_type_correct=False,
            track_correct=False,
            single_view_error_deg=6.0,
            track_view_error_deg=float("nan"),
            track_steps=2,
            query_ms=20.0,
        ),
    ]
    figures = summarise(outcomes, bank_images=8, excluded_bank_images=3)
    assert (figures["queries"], figures["bank_images"], figures["excluded_bank_images"]) == (
        4,
        8,
        3,
    )
    single, tracking = figures["single_view"], figures["tracking"]
    assert single["type_accuracy"] == 0.75 and single["view_accuracy"] == 0.5
    # Errors of the three right types: 2, 20, 6: median 6; p95 = 6 + 0.9 * (20 - 6) = 18.6.
    assert single["view_error_deg_median"] == pytest.approx(6.0)
    assert single["view_error_deg_p95"] == pytest.approx(18.6)
    assert tracking["type_accuracy"] == 0.75 and tracking["accuracy"] == 0.5
    assert tracking["near_grid_accuracy"] == 0.5  # the first and third are near the grid
    assert tracking["on_grid_accuracy"] is None  # no query at a bank viewpoint
    # Errors of the three right tracked types: 1, 3, 30: median 3; p95 = 3 + 0.9 * 27 = 27.3.
    assert tracking["view_error_deg_median"] == pytest.approx(3.0)
    assert tracking["view_error_deg_p95"] == pytest.approx(27.3)
    assert tracking["mean_steps"] == pytest.approx(1.75)
    # Of the three right tracked types, the second's images disagreed: 2 of 3 settled, errors 1
    # and 30: median 15.5; p95 = 1 + 0.95 * 29 = 28.55.
    assert tracking["settled"] == {
        "fraction": pytest.approx(2 / 3),
        "view_error_deg_median": pytest.approx(15.5),
        "view_error_deg_p95": pytest.approx(28.55),
    }
    # Times 4, 10, 40, 20: median 15; p95 = 20 + 0.85 * 20 = 37.
    assert figures["timing"] == {
        "query_ms_median": pytest.approx(15.0),
        "query_ms_p95": pytest.approx(37.0),
    }


def test_queries_that_are_bank_images_are_split_off() -> None:
    features = Features(np.zeros((5, 2), np.float32), np.zeros((5, 128), np.float32))
    entries = [
        BankEntry(0, 0, features, os.path.join("src", "A", "0.png")),
        BankEntry(0, 1, features, os.path.join("src", "A", "90.png")),
    ]
    bank = Bank(DetectorConfig(), [RobotInfo("A")], [0.0, 90.0, 180.0, 270.0], entries)
    image = np.zeros((4, 4), np.uint8)
    same_file = LabelledImage(0, 0.0, image, os.path.join("src", "A", "0.png"))
    same_view = LabelledImage(0, 90.0, image, os.path.join("src", "A", "90.jpg"))
    unseen = LabelledImage(0, 45.0, image, os.path.join("src", "A", "45.png"))
    kept, excluded = split_bank_images(bank, [same_file, same_view, unseen], "src")
    assert excluded == [same_file, same_view] and kept == [unseen]
    # Queries from another folder: a copy of a bank view there is another source; the bank's
    # own file is still a bank image.
    copy = LabelledImage(0, 90.0, image, os.path.join("elsewhere", "A", "90.png"))
    kept, excluded = split_bank_images(bank, [same_file, copy], "elsewhere")
    assert excluded == [same_file] and kept == [copy]
