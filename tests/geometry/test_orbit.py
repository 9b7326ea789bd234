"""Orbit steps around a receiver, and a receiver's pose from the viewpoint it is seen from."""

from __future__ import annotations

import math

import pytest

from tropha_cli.geometry.motion import dead_reckon
from tropha_cli.geometry.orbit import orbit_plan, orbit_target, receiver_from_view, view_angle_of
from tropha_cli.geometry.transforms import Pose2D


@pytest.mark.parametrize("step_deg", [45.0, -45.0, 20.0, 90.0])
@pytest.mark.parametrize("bearing_deg", [0.0, 12.0, -30.0])
def test_orbit_keeps_the_range_and_faces_the_receiver(step_deg: float, bearing_deg: float) -> None:
    b = math.radians(bearing_deg)
    centre = (1.2 * math.cos(b), 1.2 * math.sin(b))
    end = dead_reckon(Pose2D(), orbit_plan(centre, math.radians(step_deg)))
    assert math.hypot(end.x_m - centre[0], end.y_m - centre[1]) == pytest.approx(1.2, abs=1e-9)
    facing = math.atan2(centre[1] - end.y_m, centre[0] - end.x_m)
    assert math.remainder(end.theta_rad - facing, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    # Seen from the receiver, the robot moved by the step, counter-clockwise for positive steps.
    before = math.atan2(-centre[1], -centre[0])
    after = math.atan2(end.y_m - centre[1], end.x_m - centre[0])
    assert math.degrees(math.remainder(after - before, 2 * math.pi)) == pytest.approx(step_deg)


def test_orbit_chord_is_the_design_notes_formula() -> None:
    # docs/design.md: turn b - (90 - s/2), drive 2 R sin(s/2), turn 90 + s/2.
    plan = orbit_plan((1.0, 0.0), math.radians(45.0))
    assert math.degrees(plan.rotate1_rad) == pytest.approx(-(90 - 22.5))
    assert plan.straight_m == pytest.approx(2 * math.sin(math.radians(22.5)))
    assert math.degrees(plan.rotate2_rad) == pytest.approx(90 + 22.5)


@pytest.mark.parametrize("view_deg", [0.0, 90.0, 135.0, 270.0, 359.0])
def test_receiver_pose_from_its_view_inverts_the_view(view_deg: float) -> None:
    receiver = Pose2D(0.3, -0.2, math.radians(40.0))
    a = math.radians(view_deg)
    # The bank convention: viewpoint a stands at (sin a, -cos a) in the receiver's frame.
    camera = receiver.compose(Pose2D(1.1 * math.sin(a), -1.1 * math.cos(a), 0.0))
    assert math.degrees(view_angle_of(receiver, (camera.x_m, camera.y_m))) == pytest.approx(
        view_deg % 360
    )
    back = receiver_from_view((receiver.x_m, receiver.y_m), (camera.x_m, camera.y_m), a)
    assert back.theta_rad == pytest.approx(receiver.theta_rad)


def test_orbit_target_of_zero_step_stays_put() -> None:
    target = orbit_target((1.0, 0.5), 0.0)
    assert (target.x_m, target.y_m) == pytest.approx((0.0, 0.0), abs=1e-12)
