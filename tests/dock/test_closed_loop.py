"""Closing the loop: measure, plan, move with odometry errors, re-measure (issue 3, section 4).

From starting poses up to 400 mm and 45 degrees from the docking pose (with the marker in view),
the coils must end within 2 mm and 1 degree in at most 3 moves in at least 99 % of seeded
trials. The default run is short; ``-m slow`` runs the full-size version.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from dock_scenario import (
    Observe,
    RenderedObserver,
    Trial,
    projected_observation,
    run_trial,
    sample_start,
)

from tropha_cli.dock.alignment_step import MAX_MOVES
from tropha_cli.geometry.docking import docking_offset
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.sim.world.dock_scene import MAX_START_HEADING_RAD, MAX_START_OFFSET_M, MOUNT

SUCCESS_RATE = 0.99


def success_rate(trials: list[Trial]) -> float:
    return sum(t.aligned for t in trials) / len(trials)


def report(name: str, trials: list[Trial]) -> str:
    moves = np.bincount([t.moves for t in trials], minlength=MAX_MOVES + 1)
    worst = max(trials, key=lambda t: t.end.distance_m)
    return (
        f"{name}: {success_rate(trials):.1%} aligned of {len(trials)}, moves {moves.tolist()}, "
        f"worst end {worst.end.distance_m * 1000:.2f} mm"
    )


def run(count: int, observe: Observe = projected_observation, first_seed: int = 0) -> list[Trial]:
    return [run_trial(seed, observe) for seed in range(first_seed, first_seed + count)]


def test_start_poses_cover_the_stated_range() -> None:
    rng = np.random.default_rng(0)
    starts = [sample_start(rng)[0] for _ in range(300)]
    assert max(s.distance_m for s in starts) > 0.9 * MAX_START_OFFSET_M
    assert max(abs(s.theta_rad) for s in starts) > 0.9 * MAX_START_HEADING_RAD
    assert all(s.distance_m <= MAX_START_OFFSET_M for s in starts)


def test_loop_with_projected_corners() -> None:
    trials = run(400)
    print(report("projected", trials))
    assert success_rate(trials) >= SUCCESS_RATE
    assert all(t.moves <= MAX_MOVES for t in trials)


def test_loop_with_rendered_images() -> None:
    trials = run(100, RenderedObserver(), first_seed=10_000)
    print(report("rendered", trials))
    assert success_rate(trials) >= SUCCESS_RATE


@pytest.mark.slow
def test_loop_with_rendered_images_full() -> None:
    trials = run(1000, RenderedObserver(), first_seed=20_000)
    print(report("rendered, full", trials))
    assert success_rate(trials) >= SUCCESS_RATE


@pytest.mark.slow
def test_loop_with_projected_corners_full() -> None:
    trials = run(10_000, first_seed=100_000)
    print(report("projected, full", trials))
    assert success_rate(trials) >= SUCCESS_RATE


def offset_errors(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Docking offset errors (mm, deg) measured from rendered images at random start poses."""
    observe = RenderedObserver()
    rng = np.random.default_rng(seed)
    trained = observe(Pose2D(), rng)
    assert trained.camera_T_marker is not None
    pos_mm, ang_deg = [], []
    for _ in range(count):
        start, _ = sample_start(rng)
        seen = observe(start, rng)
        assert seen.camera_T_marker is not None, f"marker not found from {start}"
        offset = docking_offset(
            seen.camera_T_marker, trained.camera_T_marker, MOUNT.robot_T_camera()
        )
        truth = start.inverse()  # the dock in the start robot's frame
        pos_mm.append(math.hypot(offset.x_m - truth.x_m, offset.y_m - truth.y_m) * 1000)
        ang_deg.append(abs(math.degrees(offset.theta_rad - truth.theta_rad)))
    return np.array(pos_mm), np.array(ang_deg)


def test_docking_offset_error_from_rendered_images() -> None:
    pos_mm, ang_deg = offset_errors(60, seed=7)
    p95 = (float(np.percentile(pos_mm, 95)), float(np.percentile(ang_deg, 95)))
    print(f"docking offset error p95: {p95[0]:.2f} mm, {p95[1]:.3f} deg")
    assert p95[0] < 2.0 and p95[1] < 0.5
