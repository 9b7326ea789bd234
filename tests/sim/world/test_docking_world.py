"""The simulated docking world: its truth, its charger physics and its faults."""

from __future__ import annotations

import math

import pytest

from tropha_cli.errors import CameraError
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.sim.world import docking_world as world


@pytest.mark.parametrize("name", [s.name for s in world.RECEIVERS])
def test_every_receiver_carries_its_marker_over_its_coil(name: str) -> None:
    receiver = world.build_receiver(name)
    # The marker's centre is the coil's centre, on the coil side's face.
    centre = receiver.robot_T_marker @ [*world.MARKER.object_points_m.mean(axis=0), 1.0]
    assert (float(centre[0]), float(centre[1])) == pytest.approx(receiver.coil_xy_m)
    nx, ny = receiver.coil_normal
    half = {0: receiver.model.size_m[1], 180: receiver.model.size_m[1]}.get(
        receiver.spec.coil_view_deg, receiver.model.size_m[0]
    )
    assert abs(centre[0] * nx + centre[1] * ny) <= half / 2 + 1e-6


@pytest.mark.parametrize("name", ["R1", "R3", "R4"])
def test_at_the_dock_the_coils_face_each_other_and_charge(name: str) -> None:
    receiver = world.build_receiver(name)
    w = world.DockingWorld(receiver, Pose2D(0.2, -0.1, 0.7), Pose2D(), seed=1)
    w.start = w.receiver_pose.compose(world.dock_pose(receiver))
    m = w.coil_misalignment()
    assert (m.lateral_m, m.yaw_rad, m.gap_m) == pytest.approx(
        (0.0, 0.0, world.COIL_GAP_M), abs=1e-9
    )
    assert w.charging_current_a() == 0.0  # off
    w.enable()
    assert w.charging_current_a() >= 0.9 * world.CHARGER.current_limit_a


def test_current_falls_with_lateral_offset_as_the_rig_measures() -> None:
    receiver = world.build_receiver("R1")
    currents = []
    for lateral_mm in (0, 15, 25):
        w = world.DockingWorld(receiver, Pose2D(), Pose2D())
        dock = world.dock_pose(receiver).compose(Pose2D(0.0, lateral_mm / 1000, 0.0))
        w.start = dock
        assert abs(w.coil_misalignment().lateral_m * 1000) == pytest.approx(lateral_mm, abs=1e-6)
        w.enable()
        currents.append(w.charging_current_a())
    # The rig's simulated pair keeps 90 % of its peak to about 11.5 mm (README, rig).
    assert currents[0] >= 0.9 * world.CHARGER.current_limit_a
    assert currents[0] > currents[1] > currents[2]
    assert currents[1] < 0.9 * currents[0]


def test_moves_take_time_and_the_odometry_is_what_was_commanded() -> None:
    w = world.DockingWorld(world.build_receiver("R4"), Pose2D(), Pose2D(1.0, 0.0, math.pi), seed=3)
    w.turn(math.radians(90))
    w.drive(0.3)
    assert w.odometry().x_m == pytest.approx(0.0, abs=1e-12)
    assert w.odometry().y_m == pytest.approx(0.3)
    assert w.now_ns() == pytest.approx(
        (math.radians(90) / world.TURN_RATE_RAD_S + 0.3 / world.DRIVE_SPEED_M_S) * 1e9, rel=1e-6
    )
    # The true pose drifted from the odometry (motion errors), but only a little.
    true = w.transmitter_pose.relative_to(w.start)
    assert 0 < math.hypot(true.x_m - 0.0, true.y_m - 0.3) < 0.02


def test_faults_push_the_receiver_and_kill_the_camera() -> None:
    receiver = world.build_receiver("R1")
    w = world.DockingWorld(
        receiver, Pose2D(), world.dock_pose(receiver), faults=world.Faults(push_after_align_m=0.02)
    )
    w.enable()
    assert abs(w.coil_misalignment().lateral_m) == pytest.approx(0.02, abs=1e-9)
    assert w.charging_current_a() < 0.9 * world.CHARGER.current_limit_a
    dead = world.DockingWorld(receiver, Pose2D(), Pose2D(), faults=world.Faults(camera_dead=True))
    with pytest.raises(CameraError):
        dead.read()
