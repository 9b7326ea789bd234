"""Calibrating the transmitter in the simulated world: the camera mount and the odometry scales.

The world renders with the true mount (``world.MOUNT``) and moves the base with a systematic
3 % odometry error; the mount file believed is 2 deg / 10 mm off. Calibration must recover
the truth, and docking with the calibrated files must do as well as with the true ones.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from tropha_cli.bank.features import to_gray8
from tropha_cli.dock.calibration.mount import (
    DEFAULT_MOTIONS,
    MotionObservation,
    calibrate_mount,
    observe_motions,
)
from tropha_cli.dock.calibration.odometry import ODOMETRY_MOTIONS, calibrate_odometry
from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.run import trials as sim_trials
from tropha_cli.dock.run.inputs import DockInputs
from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import Pose2D, compose, invert
from tropha_cli.sim.world import docking_world as world
from tropha_cli.vision.budgets import IMAGE_FILE_TIMEOUT_MS
from tropha_cli.vision.marker import estimate_marker_pose, parse_marker_spec

TRUE = world.MOUNT
WRONG = dataclasses.replace(TRUE, x_m=TRUE.x_m + 0.010, yaw_rad=TRUE.yaw_rad + math.radians(2.0))
TURN_SCALE, DISTANCE_SCALE = 1.03, 0.97


@pytest.fixture(scope="module")
def files(sim_world: Path) -> DockInputs:
    return DockInputs.from_world(sim_world)


def _synthetic(mount: CameraMount, motions, turn_scale=1.0, distance_scale=1.0):
    """Exact observations of a marker 0.6 m ahead, for a base with the given true scales."""
    x = mount.robot_T_camera()
    world_T_m = Pose2D(0.6, 0.05, math.pi).to_transform()
    world_T_m[2, 3] = 0.1
    pose, out = Pose2D(), []
    for kind, amount in motions:
        if kind == "face":
            continue  # the marker never leaves the view here
        c0 = compose(invert(compose(pose.to_transform(), x)), world_T_m)
        if kind == "turn":
            true, odo = Pose2D(0, 0, turn_scale * amount), Pose2D(0, 0, amount)
        else:
            true, odo = Pose2D(distance_scale * amount, 0, 0), Pose2D(amount, 0, 0)
        pose = pose.compose(true)
        c1 = compose(invert(compose(pose.to_transform(), x)), world_T_m)
        out.append(MotionObservation(c0, c1, odo, kind, amount))
    return out


def test_exact_observations_give_the_exact_mount_whatever_the_odometry_scale() -> None:
    mount = CameraMount(-0.1, 0.012, 0.25, math.radians(0.7), math.radians(15), math.radians(2))
    obs = _synthetic(mount, DEFAULT_MOTIONS, TURN_SCALE, DISTANCE_SCALE)
    result = calibrate_mount(obs, z_m=0.25)
    got = result.mount
    assert np.allclose(
        [got.x_m, got.y_m, got.roll_rad, got.pitch_rad, got.yaw_rad],
        [mount.x_m, mount.y_m, mount.roll_rad, mount.pitch_rad, mount.yaw_rad],
        atol=1e-9,
    )
    assert got.z_m == 0.25  # kept: planar motion does not observe it
    assert result.turn_scale == pytest.approx(TURN_SCALE)
    assert result.distance_scale == pytest.approx(DISTANCE_SCALE)
    assert max(result.translation_residuals_mm) < 1e-6
    odo = calibrate_odometry(obs, mount)
    assert odo.turn_scale == pytest.approx(TURN_SCALE)
    assert odo.distance_scale == pytest.approx(DISTANCE_SCALE)
    base, diameter = odo.corrected(235.0, 72.0)
    assert diameter == pytest.approx(72.0 * DISTANCE_SCALE)
    assert base == pytest.approx(235.0 * DISTANCE_SCALE / TURN_SCALE)


def test_motions_that_cannot_fix_the_mount_are_refused() -> None:
    only_turns = [m for m in DEFAULT_MOTIONS if m[0] != "drive"]
    only_drives = [m for m in DEFAULT_MOTIONS if m[0] != "turn"]
    with pytest.raises(DataError, match="no straight drive"):
        calibrate_mount(_synthetic(TRUE, only_turns))
    with pytest.raises(DataError, match="no turn"):
        calibrate_mount(_synthetic(TRUE, only_drives))
    with pytest.raises(DataError, match="at least one turn and one drive"):
        calibrate_odometry(_synthetic(TRUE, only_turns), TRUE)


def _world(seed: int, turn_scale: float = TURN_SCALE, distance_scale: float = DISTANCE_SCALE):
    receiver = world.build_receiver("R1")
    # In front of the marker: the docking pose, 0.4 m back (where the marker phase begins).
    start = world.dock_pose(receiver, 0.4)
    return world.DockingWorld(
        receiver, Pose2D(), start, seed, turn_scale=turn_scale, distance_scale=distance_scale
    )


def _observe(files: DockInputs, sim: world.DockingWorld, motions):
    spec = parse_marker_spec(files.references["R1"].marker)

    def look():
        # The frame budget (80 ms) is the live loop's; here a loaded CI machine must not make
        # a frame time out (the calibration, not the budget, is under test)
        found = estimate_marker_pose(
            to_gray8(sim.read().image), spec, files.transmitter.camera,
            timeout_ms=IMAGE_FILE_TIMEOUT_MS,
        )  # fmt: skip
        return found.camera_T_marker if found.found else None

    return observe_motions(look, sim.turn, sim.drive, sim.odometry, motions)


def calibrated_mount(files: DockInputs, seed: int = 0) -> CameraMount:
    """The mount calibrated in the world, starting from the WRONG belief (only its z is kept)."""
    sim = _world(seed)
    return calibrate_mount(_observe(files, sim, DEFAULT_MOTIONS), z_m=WRONG.z_m).mount


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_mount_2_deg_10_mm_off_is_recovered(files, seed: int) -> None:
    # Measured over these seeds: x, y within 5.6 mm, yaw 0.45 deg, pitch 0.1 deg, roll 0.7 deg
    # (seeds 0-1: 2.1 mm, 0.28 deg yaw); the limits leave a little room above that.
    got = calibrated_mount(files, seed)
    assert abs(got.x_m - TRUE.x_m) <= 0.006 and abs(got.y_m - TRUE.y_m) <= 0.006
    assert abs(math.degrees(got.yaw_rad - TRUE.yaw_rad)) <= 0.5
    assert abs(math.degrees(got.pitch_rad - TRUE.pitch_rad)) <= 0.3
    assert abs(math.degrees(got.roll_rad - TRUE.roll_rad)) <= 0.8
    # and the believed one is really that far off, so the test is not trivially passing
    assert abs(math.degrees(WRONG.yaw_rad - got.yaw_rad)) > 1.5
    assert abs(WRONG.x_m - got.x_m) > 0.004


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_odometry_3_percent_off_is_recovered_to_about_half_a_percent(files, seed: int) -> None:
    sim = _world(seed)
    obs = _observe(files, sim, ODOMETRY_MOTIONS)
    got = calibrate_odometry(obs, calibrated_mount(files, seed))
    assert got.turn_scale == pytest.approx(TURN_SCALE, abs=0.006)  # measured <= 0.0052
    assert got.distance_scale == pytest.approx(DISTANCE_SCALE, abs=0.006)


def _docking(files: DockInputs, mount: CameraMount, scale: tuple[float, float], count: int):
    context = files.with_mount(mount).context(proc.ProcedureConfig())
    matcher = files.matcher()

    def scaled(sim: world.DockingWorld) -> None:
        # run_trial builds its own world; its base takes the odometry error here.
        sim._base.turn_scale, sim._base.distance_scale = scale

    results = [
        sim_trials.run_trial(spec, context, matcher, on_world=scaled)
        for spec in sim_trials.draw_trials(count, 11, ("R1", "R2", "R3", "R4"))
    ]
    docked = sum(r.docked for r in results)
    quick = sum(r.docked and r.alignment_moves <= 3 for r in results)
    return docked, quick


def _restored(files: DockInputs, count: int) -> tuple[tuple[int, int], ...]:
    """(docked, aligned in <= 3 moves) of ``count`` trials with the true, the wrong and the
    calibrated mount and odometry."""
    truth = _docking(files, TRUE, (1.0, 1.0), count)
    wrong = _docking(files, WRONG, (TURN_SCALE, DISTANCE_SCALE), count)
    # Calibrated: the mount from the world, and the base's wheel geometry corrected, so its
    # true motion is the commanded one again (to the calibration's residual).
    sim = _world(0)
    odo = calibrate_odometry(_observe(files, sim, ODOMETRY_MOTIONS), calibrated_mount(files))
    residual = (TURN_SCALE / odo.turn_scale, DISTANCE_SCALE / odo.distance_scale)
    calibrated = _docking(files, calibrated_mount(files), residual, count)
    print(
        f"docked / aligned in <= 3 moves of {count}: true {truth}, wrong {wrong}, "
        f"calibrated {calibrated}"
    )
    return truth, wrong, calibrated


def test_calibrated_files_dock_every_trial_of_a_short_run(files) -> None:
    """The CI-sized run of the soak below: 8 trials, every one docked with the calibrated files,
    as quickly as with the true ones (measured: 8 of 8 docked, 8 of 8 within 3 moves). A
    calibration gone wrong (a mount degrees off) fails it; the finer effect of the 2 deg / 10 mm
    error itself (fewer trials within 3 moves) needs the soak's 40 trials to show."""
    truth, _, calibrated = _restored(files, 8)
    assert truth[0] == calibrated[0] == 8
    assert calibrated[1] >= truth[1] - 1


@pytest.mark.slow
def test_calibrated_files_restore_the_docking_of_the_correctly_measured_robot(files) -> None:
    truth, wrong, calibrated = _restored(files, 40)
    assert calibrated[0] >= truth[0] - 1 and calibrated[1] >= truth[1] - 2
    assert wrong[1] < truth[1]
