"""Closing the loop: measure, plan, move with odometry errors, re-measure (issue 3, section 4).

From starting poses up to 400 mm and 45 degrees from the docking pose (with the marker in view),
the coils must end within 2 mm and 1 degree in at most 3 moves in at least 99 % of seeded
trials. The default run is short; ``-m slow`` runs the full-size version.

Real-world errors: the loop with a camera calibrated from rendered board views (not the true
one), and with a mount file that is off by 1 degree of yaw or 10 mm; the figures asserted are
the measured ones (README, "Measured figures") with a margin of about 4 standard deviations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from dock_scenario import (
    Observe,
    ProjectedObserver,
    RenderedObserver,
    Trial,
    calibrated_camera,
    mount_with_error,
    projected_observation,
    run_trial,
    sample_start,
)

from tropha_cli.dock.procedure.alignment_step import MAX_MOVES
from tropha_cli.geometry.docking import CameraMount, docking_offset
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.sim.world.dock_scene import (
    CAMERA,
    MAX_START_HEADING_RAD,
    MAX_START_OFFSET_M,
    MOUNT,
)
from tropha_cli.vision.camera import CameraModel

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


def run(
    count: int,
    observe: Observe = projected_observation,
    first_seed: int = 0,
    mount: CameraMount = MOUNT,
) -> list[Trial]:
    return [run_trial(seed, observe, mount=mount) for seed in range(first_seed, first_seed + count)]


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


# --- real-world errors: a calibrated camera, a mount file that is a little off ---------------

# Measured on 2000 seeded trials (corners projected, 0.1 px noise): true camera and mount 99.3 %;
# calibrated camera 99.1 %; mount yaw +1 deg 91.5 %, -1 deg 92.3 %; mount x or y 10 mm 99.3-99.5 %.
CALIBRATED_RATE = 0.97
MOUNT_OFFSET_RATE = 0.97
MOUNT_YAW_RATE = (0.85, 0.97)


@pytest.fixture(scope="module")
def calibrated() -> CameraModel:
    camera = calibrated_camera()
    # Close to the true camera but not it: the loop must live with a calibration's errors.
    assert camera.fx == pytest.approx(CAMERA.fx, rel=0.003)
    assert camera.cx == pytest.approx(CAMERA.cx, abs=2.0)
    assert abs(camera.fx - CAMERA.fx) > 1e-3 or abs(camera.cx - CAMERA.cx) > 1e-3
    assert not np.allclose(camera.dist_coeffs, CAMERA.dist_coeffs)
    return camera


def test_loop_with_a_calibrated_camera(calibrated: CameraModel) -> None:
    trials = run(400, ProjectedObserver(calibrated))
    print(report("calibrated camera, projected", trials))
    assert success_rate(trials) >= CALIBRATED_RATE


def test_loop_with_a_calibrated_camera_on_rendered_images(calibrated: CameraModel) -> None:
    trials = run(100, RenderedObserver(calibrated), first_seed=10_000)
    print(report("calibrated camera, rendered", trials))
    assert success_rate(trials) >= CALIBRATED_RATE


@pytest.mark.parametrize(("x_mm", "y_mm"), [(10.0, 0.0), (0.0, 10.0)])
def test_a_10_mm_mount_error_costs_little(x_mm: float, y_mm: float) -> None:
    trials = run(400, mount=mount_with_error(x_mm=x_mm, y_mm=y_mm))
    print(report(f"mount off by x {x_mm:g} mm, y {y_mm:g} mm", trials))
    assert success_rate(trials) >= MOUNT_OFFSET_RATE


def test_a_1_degree_mount_yaw_error_drops_the_loop_to_about_90_percent() -> None:
    exact = run(400)
    trials = run(400, mount=mount_with_error(yaw_deg=1.0))
    print(report("mount yaw off by 1 deg", trials))
    low, high = MOUNT_YAW_RATE
    assert low <= success_rate(trials) <= high
    assert success_rate(trials) < success_rate(exact)
    # The loop still converges: it runs out of moves, it is not led astray.
    assert max(t.end.distance_m for t in trials) < 0.02


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "yaw_deg", "x_mm", "rates"),
    [
        ("yaw +1 deg", 1.0, 0.0, MOUNT_YAW_RATE),
        ("yaw -1 deg", -1.0, 0.0, MOUNT_YAW_RATE),
        ("x 10 mm", 0.0, 10.0, (MOUNT_OFFSET_RATE, 1.0)),
    ],
)
def test_mount_errors_full(name: str, yaw_deg: float, x_mm: float, rates: tuple) -> None:
    trials = run(2000, first_seed=100_000, mount=mount_with_error(yaw_deg=yaw_deg, x_mm=x_mm))
    print(report(f"mount {name}, full", trials))
    assert rates[0] <= success_rate(trials) <= rates[1]


@pytest.mark.slow
def test_loop_with_a_calibrated_camera_full(calibrated: CameraModel) -> None:
    trials = run(2000, ProjectedObserver(calibrated), first_seed=100_000)
    print(report("calibrated camera, projected, full", trials))
    assert success_rate(trials) >= CALIBRATED_RATE


@pytest.mark.slow
@pytest.mark.timeout(1200)  # 1000 rendered trials: several minutes on a busy 2-core machine
def test_loop_with_a_calibrated_camera_on_rendered_images_full(calibrated: CameraModel) -> None:
    trials = run(1000, RenderedObserver(calibrated), first_seed=20_000)
    print(report("calibrated camera, rendered, full", trials))
    assert success_rate(trials) >= CALIBRATED_RATE
