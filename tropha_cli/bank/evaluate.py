"""Evaluating a bank on labelled query images: single-view and tracked accuracy, query time.

An evaluation must not score what the bank was built from: :func:`split_bank_images` leaves out
the queries that are bank images, and the figures count them.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from tropha_cli.bank.model import Bank
from tropha_cli.bank.scoring import (
    BankMatcher,
    Scores,
    best_state,
    likelihood_from_similarity,
)
from tropha_cli.estimate.grid_filter import (
    DOB_THRESHOLD,
    MIN_VIEWS,
    SIDE_ODDS,
    degree_of_belief,
)
from tropha_cli.estimate.tracking import step_in_views, track
from tropha_cli.estimate.viewpoint import ViewOffsets, image_view_deg

NEAR_GRID_DEG = 5.0  # "near-grid" queries: within this of a bank viewpoint (issue: unseen views)


@dataclass(frozen=True)
class LabelledImage:
    """A query image with its true robot (bank index) and viewpoint angle."""

    robot: int
    angle_deg: float
    image: np.ndarray
    source: str = ""


@dataclass(frozen=True)
class EvalConfig:
    """How queries are scored and tracked.

    Tracking follows the docking procedure's identify phase: up to a full turn around the
    receiver (``max_steps`` None: 360 / step_deg images), accepted as the procedure accepts.
    """

    step_deg: float = 45.0
    max_steps: int | None = None
    threshold: float = DOB_THRESHOLD
    min_views: int = MIN_VIEWS
    min_side_odds: float = SIDE_ODDS  # the grid filter's side test (0: off)
    kernel: tuple[float, ...] = (1.0,)
    floor: float = 1.0  # likelihood = inliers + floor
    exhaustive: bool = False  # score every bank image (the paper's method) instead of the index
    # Accept once the images also agree on the viewpoint (estimate/tracking.py, ``accepts``);
    # False: on the degree of belief alone, the paper's rule.
    settle_views: bool = True
    near_grid_deg: float = NEAR_GRID_DEG

    @property
    def track_images(self) -> int:
        """Images a track fuses at most: ``max_steps``, or one full turn at ``step_deg``.

        A step of 0 (no move between images) is one image: the same view again adds nothing.
        """
        if self.max_steps:
            return self.max_steps
        return max(1, round(360.0 / abs(self.step_deg))) if self.step_deg else 1


@dataclass(frozen=True)
class QueryOutcome:
    """One row of the per-query CSV.

    *_view_est_deg: the continuous viewpoint estimate; *_view_error_deg: its circular distance to
    the image's true angle, NaN when the robot type was wrong. track_view_spread_deg: how far the
    track's images disagreed on the viewpoint (NaN for one image); track_view_settled: within
    ``VIEW_SETTLED_DEG``.
    """

    source: str
    robot_true: str
    angle_deg: float
    view_true_deg: float
    single_robot: str
    single_view_deg: float
    single_dob: float
    single_view_est_deg: float
    single_view_error_deg: float
    type_correct: bool
    view_correct: bool
    track_robot: str
    track_view_deg: float
    track_view_est_deg: float
    track_view_error_deg: float
    track_view_spread_deg: float
    track_view_settled: bool
    track_steps: int
    track_accepted: bool
    track_type_correct: bool
    track_correct: bool
    on_grid: bool
    near_grid: bool
    query_ms: float


def split_bank_images(
    bank: Bank, queries: Sequence[LabelledImage], query_root: str | os.PathLike[str]
) -> tuple[list[LabelledImage], list[LabelledImage]]:
    """The queries that are not bank images, and those that are.

    A query is a bank image when it is the same file as a bank entry, or shows the same robot at
    the same angle as an entry that came from the same source folder (another copy of that view).
    Paths are compared after resolving links (a link to a bank image is that image).
    """
    root = os.path.realpath(query_root)
    files = {os.path.realpath(e.source) for e in bank.entries if e.source}
    views = {
        _key(e.robot, bank.angles_deg[e.view])
        for e in bank.entries
        if e.source and os.path.realpath(e.source).startswith(root + os.sep)
    }
    kept: list[LabelledImage] = []
    excluded: list[LabelledImage] = []
    for q in queries:
        same_file = bool(q.source) and os.path.realpath(q.source) in files
        (excluded if same_file or _key(q.robot, q.angle_deg) in views else kept).append(q)
    return kept, excluded


def evaluate(
    bank: Bank,
    queries: Sequence[LabelledImage],
    config: EvalConfig,
    *,
    clock: Callable[[], float],
    matcher: BankMatcher | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[QueryOutcome]:
    """Score every query (timed, feature extraction included), then track from each one.

    ``clock`` returns seconds (``time.perf_counter``); the caller passes it, so that this module
    reads no clock of its own and a test can give a fake one.

    Tracking from an image at angle a feeds the images at a + k * step_deg (k = 0, 1, ...) until
    an estimate is accepted (threshold and min_views) or ``config.track_images`` were used; a
    missing image is a move without an update. The final estimate is judged against the last image's viewpoint.
    """
    matcher = matcher or BankMatcher(bank)
    if not config.exhaustive:
        matcher.build_index()  # not part of any query's time
    likelihood: dict[tuple[int, float], np.ndarray] = {}
    offsets: dict[tuple[int, float], ViewOffsets] = {}
    singles: list[tuple[Scores, float]] = []
    for i, q in enumerate(queries):
        t0 = clock()
        scores = matcher.score_image(q.image, exhaustive=config.exhaustive)
        elapsed_ms = (clock() - t0) * 1e3
        singles.append((scores, elapsed_ms))
        lik = likelihood_from_similarity(scores.similarity, floor=config.floor)
        likelihood[_key(q.robot, q.angle_deg)] = lik
        offsets[_key(q.robot, q.angle_deg)] = matcher.view_offsets(scores, lik)
        if progress:
            progress(i + 1)
    step_views = step_in_views(config.step_deg, bank.view_spacing_deg)
    kernel = np.asarray(config.kernel)
    outcomes = []
    for q, (scores, elapsed_ms) in zip(queries, singles, strict=True):
        view_true = bank.nearest_view(q.angle_deg)
        s_robot, s_view = best_state(scores.similarity)
        s_est = image_view_deg(
            offsets[_key(q.robot, q.angle_deg)], bank.angles_deg, s_robot, s_view
        )
        keys = [
            _key(q.robot, q.angle_deg + k * config.step_deg) for k in range(config.track_images)
        ]
        trace = track(
            [likelihood.get(k) for k in keys],
            step_views,
            threshold=config.threshold,
            min_views=config.min_views,
            min_side_odds=config.min_side_odds,
            kernel=kernel,
            offsets=[offsets.get(k) for k in keys],
            angles_deg=bank.angles_deg,
            settle_views=config.settle_views,
        )
        last = trace[-1]
        last_angle = q.angle_deg + (last.step - 1) * config.step_deg
        last_true = bank.nearest_view(last_angle)
        off_grid_deg = abs(_circular(q.angle_deg - bank.angles_deg[view_true]))
        outcomes.append(
            QueryOutcome(
                source=q.source,
                robot_true=bank.robots[q.robot].name,
                angle_deg=q.angle_deg,
                view_true_deg=bank.angles_deg[view_true],
                single_robot=bank.robots[s_robot].name,
                single_view_deg=bank.angles_deg[s_view],
                single_dob=degree_of_belief(likelihood[_key(q.robot, q.angle_deg)]),
                single_view_est_deg=s_est,
                single_view_error_deg=_error_deg(s_est, q.angle_deg, s_robot == q.robot),
                type_correct=s_robot == q.robot,
                view_correct=s_robot == q.robot and s_view == view_true,
                track_robot=bank.robots[last.robot].name,
                track_view_deg=bank.angles_deg[last.view],
                track_view_est_deg=last.view_deg,
                track_view_error_deg=_error_deg(last.view_deg, last_angle, last.robot == q.robot),
                track_view_spread_deg=last.view_spread_deg,
                track_view_settled=last.view_settled,
                track_steps=last.step,
                track_accepted=last.accepted,
                track_type_correct=last.robot == q.robot,
                track_correct=last.robot == q.robot and last.view == last_true,
                on_grid=off_grid_deg < 1e-6,
                near_grid=off_grid_deg <= config.near_grid_deg + 1e-6,
                query_ms=elapsed_ms,
            )
        )
    return outcomes


def _circular(angle_deg: float) -> float:
    """The angle wrapped into -180..180 degrees."""
    return (angle_deg + 180.0) % 360.0 - 180.0


def _error_deg(estimate_deg: float, true_deg: float, robot_right: bool) -> float:
    return abs(_circular(estimate_deg - true_deg)) if robot_right else float("nan")


def _key(robot: int, angle_deg: float) -> tuple[int, float]:
    return robot, round(angle_deg % 360.0, 6)


def summarise(
    outcomes: Sequence[QueryOutcome], bank_images: int, excluded_bank_images: int = 0
) -> dict:
    """The evaluation figures as one JSON-ready dict (the schema of ``tropha bank eval --json``).

    An accuracy over no query (``on_grid_accuracy`` once the bank images are left out) is None.
    View errors are over the queries whose robot type was right; ``tracking.settled`` is the
    part of those whose images agreed on the viewpoint (``fraction`` of them, and their errors).
    """
    n = len(outcomes)

    def mean(values: list[bool] | list[float] | list[int]) -> float | None:
        return float(np.mean(values)) if values else None

    def percentile(values: list[float], q: float) -> float | None:
        return float(np.percentile(values, q)) if values else None

    single_err = [o.single_view_error_deg for o in outcomes if o.type_correct]
    track_err = [o.track_view_error_deg for o in outcomes if o.track_type_correct]
    settled_err = [
        o.track_view_error_deg for o in outcomes if o.track_type_correct and o.track_view_settled
    ]
    times = [o.query_ms for o in outcomes]
    return {
        "bank_images": bank_images,
        "queries": n,
        "excluded_bank_images": excluded_bank_images,
        "single_view": {
            "type_accuracy": mean([o.type_correct for o in outcomes]),
            "view_accuracy": mean([o.view_correct for o in outcomes]),
            "view_error_deg_median": percentile(single_err, 50),
            "view_error_deg_p95": percentile(single_err, 95),
        },
        "tracking": {
            "type_accuracy": mean([o.track_type_correct for o in outcomes]),
            "accuracy": mean([o.track_correct for o in outcomes]),
            "near_grid_accuracy": mean([o.track_correct for o in outcomes if o.near_grid]),
            "on_grid_accuracy": mean([o.track_correct for o in outcomes if o.on_grid]),
            "view_error_deg_median": percentile(track_err, 50),
            "view_error_deg_p95": percentile(track_err, 95),
            "mean_steps": mean([o.track_steps for o in outcomes]),
            "settled": {
                "fraction": len(settled_err) / len(track_err) if track_err else None,
                "view_error_deg_median": percentile(settled_err, 50),
                "view_error_deg_p95": percentile(settled_err, 95),
            },
        },
        "timing": {
            "query_ms_median": percentile(times, 50),
            "query_ms_p95": percentile(times, 95),
        },
    }


def outcome_rows(outcomes: Sequence[QueryOutcome]) -> list[dict]:
    """The outcomes as CSV-ready dicts."""
    return [asdict(o) for o in outcomes]
