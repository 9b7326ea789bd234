"""Evaluating a bank on labelled query images: single-view and tracked accuracy, query time."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from tropha_cli.bank.model import Bank
from tropha_cli.bank.scoring import BankMatcher, Scores, likelihood_from_similarity
from tropha_cli.estimate.grid_filter import degree_of_belief
from tropha_cli.estimate.tracking import step_in_views, track


@dataclass(frozen=True)
class LabelledImage:
    """A query image with its true robot (bank index) and viewpoint angle."""

    robot: int
    angle_deg: float
    image: np.ndarray
    source: str = ""


@dataclass(frozen=True)
class EvalConfig:
    """How queries are scored and tracked."""

    step_deg: float = 45.0
    max_steps: int = 3
    threshold: float = 1.8
    kernel: tuple[float, ...] = (1.0,)
    floor: float = 1.0  # likelihood = inliers + floor
    exhaustive: bool = False  # score every bank image (the paper's method) instead of the index


@dataclass(frozen=True)
class QueryOutcome:
    """One row of the per-query CSV."""

    source: str
    robot_true: str
    angle_deg: float
    view_true_deg: float
    single_robot: str
    single_view_deg: float
    single_dob: float
    type_correct: bool
    view_correct: bool
    track_robot: str
    track_view_deg: float
    track_steps: int
    track_accepted: bool
    track_correct: bool
    on_grid: bool
    query_ms: float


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
    the degree of belief reaches the threshold or max_steps moves were made; a missing image is a
    move without an update. The final estimate is judged against the last image's viewpoint.
    """
    matcher = matcher or BankMatcher(bank)
    if not config.exhaustive:
        matcher.build_index()  # not part of any query's time
    likelihood: dict[tuple[int, float], np.ndarray] = {}
    singles: list[tuple[Scores, float]] = []
    for i, q in enumerate(queries):
        t0 = clock()
        scores = matcher.score_image(q.image, exhaustive=config.exhaustive)
        elapsed_ms = (clock() - t0) * 1e3
        singles.append((scores, elapsed_ms))
        likelihood[_key(q.robot, q.angle_deg)] = likelihood_from_similarity(
            scores.similarity, floor=config.floor
        )
        if progress:
            progress(i + 1)
    step_views = step_in_views(config.step_deg, bank.view_spacing_deg)
    kernel = np.asarray(config.kernel)
    outcomes = []
    for q, (scores, elapsed_ms) in zip(queries, singles, strict=True):
        view_true = bank.nearest_view(q.angle_deg)
        flat = int(np.argmax(scores.similarity))
        s_robot, s_view = divmod(flat, bank.n_views)
        sequence = [
            likelihood.get(_key(q.robot, q.angle_deg + k * config.step_deg))
            for k in range(config.max_steps)
        ]
        trace = track(sequence, step_views, threshold=config.threshold, kernel=kernel)
        last = trace[-1]
        last_angle = q.angle_deg + (last.step - 1) * config.step_deg
        last_true = bank.nearest_view(last_angle)
        outcomes.append(
            QueryOutcome(
                source=q.source,
                robot_true=bank.robots[q.robot].name,
                angle_deg=q.angle_deg,
                view_true_deg=bank.angles_deg[view_true],
                single_robot=bank.robots[s_robot].name,
                single_view_deg=bank.angles_deg[s_view],
                single_dob=degree_of_belief(likelihood[_key(q.robot, q.angle_deg)]),
                type_correct=s_robot == q.robot,
                view_correct=s_robot == q.robot and s_view == view_true,
                track_robot=bank.robots[last.robot].name,
                track_view_deg=bank.angles_deg[last.view],
                track_steps=last.step,
                track_accepted=last.accepted,
                track_correct=last.robot == q.robot and last.view == last_true,
                on_grid=abs((q.angle_deg - bank.angles_deg[view_true] + 180.0) % 360.0 - 180.0)
                < 1e-6,
                query_ms=elapsed_ms,
            )
        )
    return outcomes


def _key(robot: int, angle_deg: float) -> tuple[int, float]:
    return robot, round(angle_deg % 360.0, 6)


def summarise(outcomes: Sequence[QueryOutcome], bank_images: int) -> dict:
    """The evaluation figures as one JSON-ready dict (the schema of ``tropha bank eval --json``)."""
    n = len(outcomes)

    def mean(values: list[bool] | list[float] | list[int]) -> float:
        return float(np.mean(values)) if values else float("nan")

    on_grid = [o.track_correct for o in outcomes if o.on_grid]
    times = [o.query_ms for o in outcomes]
    return {
        "bank_images": bank_images,
        "queries": n,
        "single_view": {
            "type_accuracy": mean([o.type_correct for o in outcomes]),
            "view_accuracy": mean([o.view_correct for o in outcomes]),
        },
        "tracking": {
            "accuracy": mean([o.track_correct for o in outcomes]),
            "on_grid_accuracy": mean(on_grid),
            "mean_steps": mean([o.track_steps for o in outcomes]),
        },
        "timing": {
            "query_ms_median": float(np.median(times)) if times else float("nan"),
            "query_ms_p95": float(np.percentile(times, 95)) if times else float("nan"),
        },
    }


def outcome_rows(outcomes: Sequence[QueryOutcome]) -> list[dict]:
    """The outcomes as CSV-ready dicts."""
    return [asdict(o) for o in outcomes]
