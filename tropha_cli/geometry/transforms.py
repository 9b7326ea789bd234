"""Rigid transforms as 4x4 homogeneous matrices, elementary rotations and planar poses.

Naming follows docs/design.md ("Frames and conventions"): ``a_T_b`` maps coordinates in frame b to frame a, so
``a_T_c = a_T_b @ b_T_c``. Angles are radians and lengths metres here; the CLI converts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

# Rotation from the OpenCV optical frame (x right, y down, z forward) to the REP 103 body frame
# of the same camera (x forward, y left, z up): optical z = body x, optical x = -body y,
# optical y = -body z. Its columns are the optical axes in body coordinates (REP 103, "Suffix
# Frames": the ``_optical`` frame is the body frame rotated by roll -90 deg, yaw -90 deg).
R_BODY_OPTICAL = np.array(
    [
        [0.0, 0.0, 1.0],
        [-1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
    ]
)

# A matrix counts as a rotation when R^T R is the identity and det R = +1 within this.
ROTATION_TOL = 1e-6


def rot_x(angle_rad: float) -> np.ndarray:
    """The (3, 3) rotation by ``angle_rad`` about x."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle_rad: float) -> np.ndarray:
    """The (3, 3) rotation by ``angle_rad`` about y."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle_rad: float) -> np.ndarray:
    """The (3, 3) rotation by ``angle_rad`` about z."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """The rotation R = Rz(yaw) Ry(pitch) Rx(roll), as ROS (fixed axes x, y, z) defines it."""
    return rot_z(yaw_rad) @ rot_y(pitch_rad) @ rot_x(roll_rad)


def matrix_to_rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """The (roll, pitch, yaw) in radians of a rotation R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r = np.asarray(rotation, dtype=np.float64)
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.cos(pitch) < 1e-9:
        # Gimbal lock: only roll - yaw (or roll + yaw) is defined; put it all into roll.
        return math.atan2(-r[1, 2], r[1, 1]), pitch, 0.0
    return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])


def is_rotation(matrix: np.ndarray, tol: float = ROTATION_TOL) -> bool:
    """Whether ``matrix`` is a proper (3, 3) rotation: orthonormal with determinant +1."""
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        return False
    return bool(np.allclose(m.T @ m, np.eye(3), atol=tol) and abs(np.linalg.det(m) - 1.0) < tol)


def make_transform(rotation: ArrayLike, translation: ArrayLike) -> np.ndarray:
    """The (4, 4) transform with (3, 3) ``rotation`` and (3,) ``translation``."""
    t = np.eye(4)
    t[:3, :3] = np.asarray(rotation, dtype=np.float64)
    t[:3, 3] = np.asarray(translation, dtype=np.float64).reshape(3)
    return t


def invert(transform: np.ndarray) -> np.ndarray:
    """The inverse of a rigid (4, 4) transform (exact: R^T, -R^T t)."""
    t = np.asarray(transform, dtype=np.float64)
    r = t[:3, :3]
    return make_transform(r.T, -r.T @ t[:3, 3])


def compose(*transforms: np.ndarray) -> np.ndarray:
    """The product of (4, 4) transforms, left to right: ``compose(a_T_b, b_T_c) = a_T_c``."""
    out = np.eye(4)
    for t in transforms:
        out = out @ np.asarray(t, dtype=np.float64)
    return out


def rotation_angle_rad(rotation: np.ndarray) -> float:
    """The angle of a (3, 3) rotation about its axis, 0..pi (the geodesic distance to identity)."""
    r = np.asarray(rotation, dtype=np.float64)
    cos_angle = (np.trace(r) - 1.0) / 2.0
    return float(math.acos(min(1.0, max(-1.0, cos_angle))))


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def planar_transform(x_m: float, y_m: float, theta_rad: float) -> np.ndarray:
    """The (4, 4) transform of a pose on the floor: translation (x, y, 0), rotation about z."""
    return make_transform(rot_z(theta_rad), (x_m, y_m, 0.0))


def planar_pose(transform: np.ndarray) -> tuple[float, float, float]:
    """The floor pose (x_m, y_m, theta_rad) of a (4, 4) transform, dropping z, roll and pitch.

    theta is the heading of the transformed x axis projected onto the floor, so small tilts
    from measurement noise do not leak into it.
    """
    t = np.asarray(transform, dtype=np.float64)
    return float(t[0, 3]), float(t[1, 3]), math.atan2(t[1, 0], t[0, 0])


@dataclass(frozen=True)
class Pose2D:
    """A pose on the floor: position in metres and heading in radians."""

    x_m: float = 0.0
    y_m: float = 0.0
    theta_rad: float = 0.0

    def compose(self, other: Pose2D) -> Pose2D:
        """This pose followed by ``other`` expressed in this pose's frame (a_T_b * b_T_c)."""
        c, s = math.cos(self.theta_rad), math.sin(self.theta_rad)
        return Pose2D(
            self.x_m + c * other.x_m - s * other.y_m,
            self.y_m + s * other.x_m + c * other.y_m,
            wrap_angle(self.theta_rad + other.theta_rad),
        )

    def inverse(self) -> Pose2D:
        """The inverse pose: where the origin is, seen from this pose."""
        c, s = math.cos(self.theta_rad), math.sin(self.theta_rad)
        return Pose2D(
            -c * self.x_m - s * self.y_m,
            s * self.x_m - c * self.y_m,
            wrap_angle(-self.theta_rad),
        )

    @property
    def distance_m(self) -> float:
        """Straight-line distance from the frame origin to this pose."""
        return math.hypot(self.x_m, self.y_m)

    @classmethod
    def from_transform(cls, transform: np.ndarray) -> Pose2D:
        """The floor pose of a (4, 4) transform (see :func:`planar_pose`)."""
        return cls(*planar_pose(transform))

    def to_transform(self) -> np.ndarray:
        """The (4, 4) transform of this floor pose."""
        return planar_transform(self.x_m, self.y_m, self.theta_rad)

    def relative_to(self, base: Pose2D) -> Pose2D:
        """This pose expressed in the frame of ``base`` (inv(base) * self)."""
        return base.inverse().compose(self)
