"""The alignment step function: done, fail, correction moves, staging and the move budget."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tropha_cli.dock.procedure.alignment_step import (
    DockConfig,
    DockState,
    Done,
    Fail,
    Move,
    correction_plan,
    step,
)
from tropha_cli.geometry.docking import CameraMount, expected_marker_pose
from tropha_cli.geometry.motion import dead_reckon
from tropha_cli.geometry.transforms import Pose2D, make_transform
from tropha_cli.vision.marker import MarkerPose

MOUNT = CameraMount(0.1, 0.0, 0.3, 0.0, math.radians(20), 0.0)
CA_T_M = make_transform(np.diag([1.0, -1.0, -1.0]), (0.0, 0.0, 0.5))
CONFIG = DockConfig()


def seen_from(dock_in_robot: Pose2D) -> MarkerPose:
    """The exact marker pose a robot sees when the dock is at ``dock_in_robot``."""
    cb_T_m = expected_marker_pose(dock_in_robot.to_transform(), CA_T_M, MOUNT.robot_T_camera())
    return MarkerPose(found=True, camera_T_marker=cb_T_m, reprojection_px=0.05)


def fresh() -> DockState:
    return DockState(CA_T_M, MOUNT.robot_T_camera(), CONFIG)


def test_state_from_a_reference() -> None:
    from tropha_cli.dock.procedure.reference import DockReference
    from tropha_cli.vision.camera import CameraModel

    ref = DockReference(CA_T_M, "chessboard:7x6:30", MOUNT, CameraModel.from_fov(640, 480, 600.0))
    state = DockState.from_reference(ref)
    np.testing.assert_allclose(state.robot_T_camera, MOUNT.robot_T_camera())
    assert state.moves == 0 and state.config == DockConfig()


def test_at_the_dock_is_done() -> None:
    state, command = step(fresh(), seen_from(Pose2D(0.0003, 0.0, 0.001)))
    assert isinstance(command, Done)
    assert state.moves == 0 and len(state.offsets) == 1


def test_no_marker_fails_cleanly() -> None:
    state, command = step(fresh(), MarkerPose(found=False))
    assert isinstance(command, Fail) and "not in view" in command.reason


def test_straight_behind_the_dock_drives_straight() -> None:
    state, command = step(fresh(), seen_from(Pose2D(0.3, 0.0, 0.0)))
    assert isinstance(command, Move)
    assert command.plan.straight_m == pytest.approx(0.3)
    assert command.plan.total_turn_rad == pytest.approx(0.0, abs=1e-9)
    assert command.offset.x_m == pytest.approx(0.3)
    assert state.moves == 1


def test_executing_the_commands_exactly_reaches_the_dock() -> None:
    # With a perfect base and perfect measurements the loop ends in Done at the dock.
    robot = Pose2D(-0.3, 0.25, 0.5)  # in the dock frame
    state = fresh()
    for _ in range(CONFIG.max_moves + 1):
        state, command = step(state, seen_from(robot.inverse()))
        if not isinstance(command, Move):
            break
        robot = dead_reckon(robot, command.plan)
    assert isinstance(command, Done)
    assert robot.distance_m < 1e-9 and abs(robot.theta_rad) < 1e-9
    assert 1 <= state.moves <= 2


def test_sideways_offset_goes_via_the_staging_pose() -> None:
    # 50 mm to the side: driving there directly means two 90-degree turns.
    offset = Pose2D(0.0, 0.05, 0.0)
    plan = correction_plan(offset, CONFIG)
    reached = dead_reckon(Pose2D(), plan).relative_to(offset)  # in the dock frame
    assert reached.x_m == pytest.approx(-CONFIG.staging_distance_m)
    assert reached.y_m == pytest.approx(0.0, abs=1e-12)
    # ... unless it is the last move allowed: then straight there.
    last = correction_plan(offset, CONFIG, last_move=True)
    assert dead_reckon(Pose2D(), last).relative_to(offset).distance_m == pytest.approx(
        0.0, abs=1e-12
    )


def test_position_within_tolerance_only_turns() -> None:
    plan = correction_plan(Pose2D(0.0, 0.0015, math.radians(3)), CONFIG)
    assert plan.straight_m == 0.0 and plan.rotate1_rad == 0.0
    assert math.degrees(plan.rotate2_rad) == pytest.approx(3.0)


def test_move_budget_ends_in_fail_with_the_offset() -> None:
    state = DockState(CA_T_M, MOUNT.robot_T_camera(), CONFIG, moves=CONFIG.max_moves)
    _, command = step(state, seen_from(Pose2D(0.01, 0.0, 0.0)))
    assert isinstance(command, Fail)
    assert "not aligned after 3 moves: 10.0 mm" in command.reason
    # The last check accepts the full tolerance; earlier ones aim at half of it.
    _, early = step(fresh(), seen_from(Pose2D(0.0015, 0.0, 0.0)))
    _, final = step(state, seen_from(Pose2D(0.0015, 0.0, 0.0)))
    assert isinstance(early, Move) and isinstance(final, Done)
