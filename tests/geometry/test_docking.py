"""The docking transform (paper Eq. 5) on hand-computed cases and the paper's Points A and B."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tropha_cli.geometry.docking import (
    CameraMount,
    camera_motion,
    docking_offset,
    docking_transform,
    expected_marker_pose,
)
from tropha_cli.geometry.transforms import (
    R_BODY_OPTICAL,
    Pose2D,
    compose,
    invert,
    make_transform,
    planar_transform,
    rpy_to_matrix,
)

# Paper Fig. 8: the starting points from the docking position, mm and degrees.
POINT_A = (-254.9, -128.3, -26.5)
POINT_B = (262.3, -160.7, 36.6)

# A marker 1 m straight ahead of the camera, facing it (marker z = board normal, towards
# the camera means marker z = -optical z; rotate 180 deg about optical x).
CA_T_M = make_transform(np.diag([1.0, -1.0, -1.0]), (0.0, 0.0, 1.0))
TILTED_MOUNT = CameraMount(0.12, -0.05, 0.30, math.radians(2), math.radians(12), math.radians(-7))


def test_zero_mount_is_the_optical_rotation_at_the_origin() -> None:
    t = CameraMount().robot_T_camera()
    np.testing.assert_allclose(t[:3, :3], R_BODY_OPTICAL)
    np.testing.assert_allclose(t[:3, 3], 0)


def test_mount_translation_and_yaw() -> None:
    mount = CameraMount(x_m=0.1, y_m=0.2, z_m=0.3, yaw_rad=math.pi / 2)
    t = mount.robot_T_camera()
    np.testing.assert_allclose(t[:3, 3], [0.1, 0.2, 0.3])
    # The camera looks along the robot's +y (left) when yawed by 90 degrees.
    np.testing.assert_allclose(t[:3, 2], [0, 1, 0], atol=1e-12)


def test_backing_up_shows_the_marker_farther_away() -> None:
    # The robot 0.2 m behind the docking pose sees the marker 1.2 m ahead: dock = 0.2 m ahead.
    cb_T_m = make_transform(CA_T_M[:3, :3], (0.0, 0.0, 1.2))
    offset = docking_offset(cb_T_m, CA_T_M, CameraMount().robot_T_camera())
    assert (offset.x_m, offset.y_m, offset.theta_rad) == pytest.approx((0.2, 0.0, 0.0), abs=1e-12)


def test_turning_left_shows_the_marker_on_the_right() -> None:
    # Turned 90 deg left at the docking position: the marker is now 1 m to the camera's right
    # (optical +x), and the old camera axes are: x -> -z, y -> y, z -> +x.
    cb_R_ca = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    cb_T_m = make_transform(cb_R_ca @ CA_T_M[:3, :3], (1.0, 0.0, 0.0))
    np.testing.assert_allclose(camera_motion(cb_T_m, CA_T_M)[:3, :3], cb_R_ca, atol=1e-12)
    offset = docking_offset(cb_T_m, CA_T_M, CameraMount().robot_T_camera())
    assert (offset.x_m, offset.y_m) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert math.degrees(offset.theta_rad) == pytest.approx(-90.0)


@pytest.mark.parametrize("point", [POINT_A, POINT_B], ids=["A", "B"])
@pytest.mark.parametrize("mount", [CameraMount(), TILTED_MOUNT], ids=["zero", "tilted"])
def test_paper_points_round_trip_through_a_world_scene(
    point: tuple[float, float, float], mount: CameraMount
) -> None:
    # Built from world poses, independent of the Eq. 5 code: the robot stands at the paper's
    # point (relative to the docking pose); the marker is fixed in the world.
    x_mm, y_mm, theta_deg = point
    world_T_ra = planar_transform(1.0, 2.0, 0.3)
    ra_T_rb = planar_transform(x_mm / 1000, y_mm / 1000, math.radians(theta_deg))
    world_T_rb = world_T_ra @ ra_T_rb
    rb_T_cam = mount.robot_T_camera()
    world_T_m = world_T_ra @ rb_T_cam @ CA_T_M
    ca_T_m = invert(world_T_ra @ rb_T_cam) @ world_T_m
    cb_T_m = invert(world_T_rb @ rb_T_cam) @ world_T_m

    rb_T_ra = docking_transform(cb_T_m, ca_T_m, rb_T_cam)
    np.testing.assert_allclose(rb_T_ra, invert(ra_T_rb), atol=1e-12)
    # Going back: the docking pose seen from the current pose, then the point from the dock.
    back = docking_offset(cb_T_m, ca_T_m, rb_T_cam).inverse()
    assert back.x_m * 1000 == pytest.approx(x_mm)
    assert back.y_m * 1000 == pytest.approx(y_mm)
    assert math.degrees(back.theta_rad) == pytest.approx(theta_deg)


@pytest.mark.parametrize("point", [POINT_A, POINT_B], ids=["A", "B"])
def test_a_mount_calibrated_after_the_training_takes_both_mounts(
    point: tuple[float, float, float],
) -> None:
    # The reference was trained with the camera at TILTED_MOUNT; since then the camera sits
    # 2 deg and 10 mm elsewhere (a bump, measured again): the world poses give the truth.
    x_mm, y_mm, theta_deg = point
    moved = CameraMount(0.13, -0.04, 0.30, math.radians(2), math.radians(12), math.radians(-5))
    world_T_ra = planar_transform(1.0, 2.0, 0.3)
    ra_T_rb = planar_transform(x_mm / 1000, y_mm / 1000, math.radians(theta_deg))
    world_T_m = world_T_ra @ TILTED_MOUNT.robot_T_camera() @ CA_T_M
    ca_T_m = invert(world_T_ra @ TILTED_MOUNT.robot_T_camera()) @ world_T_m
    cb_T_m = invert(world_T_ra @ ra_T_rb @ moved.robot_T_camera()) @ world_T_m

    now, trained = moved.robot_T_camera(), TILTED_MOUNT.robot_T_camera()
    rb_T_ra = docking_transform(cb_T_m, ca_T_m, now, trained)
    np.testing.assert_allclose(rb_T_ra, invert(ra_T_rb), atol=1e-12)
    np.testing.assert_allclose(
        expected_marker_pose(rb_T_ra, ca_T_m, now, trained), cb_T_m, atol=1e-12
    )
    # The paper's one mount, either of them, is off: by about the camera's turn in heading, or
    # by millimetres in position.
    right = Pose2D.from_transform(rb_T_ra)
    for single in (now, trained):
        wrong = Pose2D.from_transform(docking_transform(cb_T_m, ca_T_m, single))
        position_mm = 1000 * math.hypot(wrong.x_m - right.x_m, wrong.y_m - right.y_m)
        heading_deg = abs(math.degrees(wrong.theta_rad - right.theta_rad))
        assert position_mm > 1.0 or heading_deg > 1.0


@pytest.mark.parametrize("point", [POINT_A, POINT_B], ids=["A", "B"])
def test_expected_marker_pose_inverts_the_chain(point: tuple[float, float, float]) -> None:
    x_mm, y_mm, theta_deg = point
    rb_T_ra = planar_transform(x_mm / 1000, y_mm / 1000, math.radians(theta_deg))
    rb_T_cam = TILTED_MOUNT.robot_T_camera()
    cb_T_m = expected_marker_pose(rb_T_ra, CA_T_M, rb_T_cam)
    offset = docking_offset(cb_T_m, CA_T_M, rb_T_cam)
    assert (offset.x_m * 1000, offset.y_m * 1000) == pytest.approx((x_mm, y_mm))
    assert math.degrees(offset.theta_rad) == pytest.approx(theta_deg)


def test_camera_noise_off_the_floor_plane_stays_out_of_the_planar_offset() -> None:
    # A small tilt of the measured marker pose about the optical axis changes roll only.
    rb_T_cam = TILTED_MOUNT.robot_T_camera()
    rb_T_ra = Pose2D(0.1, 0.05, 0.2).to_transform()
    cb_T_m = expected_marker_pose(rb_T_ra, CA_T_M, rb_T_cam)
    offset = docking_offset(cb_T_m, CA_T_M, rb_T_cam)
    tilt = make_transform(rpy_to_matrix(0.0, 0.0, 1e-3), (0, 0, 0))
    tilted = docking_offset(compose(tilt, cb_T_m), CA_T_M, rb_T_cam)
    assert tilted.x_m != offset.x_m  # the measurement did change ...
    assert tilted.theta_rad == pytest.approx(offset.theta_rad, abs=2e-3)  # ... only a little
