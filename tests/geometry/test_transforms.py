"""Rigid transforms, elementary rotations, planar poses and the body <-> optical rotation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tropha_cli.geometry.transforms import (
    R_BODY_OPTICAL,
    Pose2D,
    compose,
    invert,
    is_rotation,
    make_transform,
    matrix_to_rpy,
    planar_pose,
    planar_transform,
    rot_x,
    rot_y,
    rot_z,
    rotation_angle_rad,
    rpy_to_matrix,
    wrap_angle,
)

X, Y, Z = np.eye(3)


def test_elementary_rotations_turn_axes_counter_clockwise() -> None:
    q = math.pi / 2
    np.testing.assert_allclose(rot_z(q) @ X, Y, atol=1e-12)
    np.testing.assert_allclose(rot_x(q) @ Y, Z, atol=1e-12)
    np.testing.assert_allclose(rot_y(q) @ Z, X, atol=1e-12)


def test_rpy_is_yaw_after_pitch_after_roll() -> None:
    # roll 90 takes y to z; pitch 90 then takes z to x; yaw 90 takes x to y.
    q = math.pi / 2
    np.testing.assert_allclose(rpy_to_matrix(q, q, q) @ Y, Y, atol=1e-12)
    np.testing.assert_allclose(rpy_to_matrix(0.1, -0.2, 0.3), rot_z(0.3) @ rot_y(-0.2) @ rot_x(0.1))


@pytest.mark.parametrize("rpy", [(0.1, -0.2, 0.3), (-2.0, 1.2, 3.0), (0.0, 0.0, -1.0)])
def test_matrix_to_rpy_inverts_rpy_to_matrix(rpy: tuple[float, float, float]) -> None:
    np.testing.assert_allclose(matrix_to_rpy(rpy_to_matrix(*rpy)), rpy, atol=1e-12)


def test_optical_frame_is_the_rep103_rotation() -> None:
    # REP 103: the optical frame is the body frame rotated by roll -90 deg and yaw -90 deg.
    np.testing.assert_allclose(
        R_BODY_OPTICAL, rpy_to_matrix(-math.pi / 2, 0, -math.pi / 2), atol=1e-12
    )
    np.testing.assert_allclose(R_BODY_OPTICAL @ Z, X)  # optical forward = body forward
    np.testing.assert_allclose(R_BODY_OPTICAL @ X, -Y)  # optical right = body -left
    np.testing.assert_allclose(R_BODY_OPTICAL @ Y, -Z)  # optical down = body -up
    assert is_rotation(R_BODY_OPTICAL)


def test_is_rotation_rejects_reflections_scales_and_shapes() -> None:
    assert is_rotation(rpy_to_matrix(0.3, 0.2, 0.1))
    assert not is_rotation(np.diag([1.0, 1.0, -1.0]))
    assert not is_rotation(2 * np.eye(3))
    assert not is_rotation(np.eye(4))
    assert not is_rotation(np.full((3, 3), np.nan))


def test_invert_and_compose() -> None:
    t = make_transform(rpy_to_matrix(0.4, -0.1, 2.0), (1.0, -2.0, 0.5))
    np.testing.assert_allclose(compose(t, invert(t)), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(invert(t), np.linalg.inv(t), atol=1e-12)
    # A point 1 m ahead of a frame that sits at (2, 0) facing +y is at (2, 1).
    a_T_b = planar_transform(2.0, 0.0, math.pi / 2)
    np.testing.assert_allclose((a_T_b @ [1, 0, 0, 1])[:3], [2, 1, 0], atol=1e-12)


def test_rotation_angle_and_wrap() -> None:
    assert rotation_angle_rad(rot_x(0.7)) == pytest.approx(0.7)
    assert rotation_angle_rad(np.eye(3)) == 0.0
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-math.pi) == pytest.approx(-math.pi)


def test_planar_pose_ignores_small_tilt() -> None:
    t = planar_transform(0.3, -0.2, 0.5) @ make_transform(rot_x(0.01) @ rot_y(-0.02), (0, 0, 0.1))
    x, y, theta = planar_pose(t)
    assert (x, y) == pytest.approx((0.3, -0.2))
    assert theta == pytest.approx(0.5, abs=5e-4)  # second order in the tilt


def test_pose2d_compose_inverse_matches_matrices() -> None:
    a, b = Pose2D(0.3, -0.1, 0.7), Pose2D(-0.25, 0.4, -2.5)
    ab = a.compose(b)
    np.testing.assert_allclose(ab.to_transform(), a.to_transform() @ b.to_transform(), atol=1e-12)
    identity = a.compose(a.inverse())
    assert (identity.x_m, identity.y_m, identity.theta_rad) == pytest.approx((0, 0, 0), abs=1e-12)
    rel = ab.relative_to(a)
    assert (rel.x_m, rel.y_m, rel.theta_rad) == pytest.approx((b.x_m, b.y_m, b.theta_rad))
    assert Pose2D(0.3, 0.4).distance_m == pytest.approx(0.5)
