"""The docking transform of the paper (section 3.3, Eq. 5) and the camera mount it needs.

Frames (docs/design.md, "Coil alignment"): CA the camera at the docking position, CB the camera now,
RA the robot at the docking position, RB the robot now, M the marker.

    CB_T_CA = CB_T_M inv(CA_T_M)
    RB_T_RA = RB_T_CB CB_T_CA CA_T_RA,   CA_T_RA = inv(RB_T_CB)   (the same mount)

RB_T_CB is the camera mount: the OpenCV optical frame of the camera in the robot frame.

The paper's camera sits where it sat when the reference was trained. A mount calibrated again
after the training (it was bumped, or first measured then) is not: CA_T_RA is then the inverse
of the mount the reference was trained with (RA_T_CA), and RB_T_CB the mount now. With the
two equal this is Eq. 5, computed by the same operations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tropha_cli.geometry.transforms import (
    R_BODY_OPTICAL,
    Pose2D,
    compose,
    invert,
    make_transform,
    rpy_to_matrix,
)


@dataclass(frozen=True)
class CameraMount:
    """The camera's pose on the transmitter robot, as the mount file states it.

    The body frame of the camera (REP 103: x along the optical axis, y left, z up) sits at
    (x_m, y_m, z_m) in the robot frame, rotated by R = Rz(yaw) Ry(pitch) Rx(roll). All zeros =
    camera at the robot origin looking straight ahead.
    """

    x_m: float = 0.0
    y_m: float = 0.0
    z_m: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0

    def robot_T_body(self) -> np.ndarray:
        """The (4, 4) pose of the camera body frame in the robot frame."""
        rotation = rpy_to_matrix(self.roll_rad, self.pitch_rad, self.yaw_rad)
        return make_transform(rotation, (self.x_m, self.y_m, self.z_m))

    def robot_T_camera(self) -> np.ndarray:
        """The (4, 4) pose of the OpenCV optical frame in the robot frame (RB_T_CB of Eq. 5)."""
        return compose(self.robot_T_body(), make_transform(R_BODY_OPTICAL, np.zeros(3)))


def camera_motion(cb_T_m: np.ndarray, ca_T_m: np.ndarray) -> np.ndarray:
    """CB_T_CA = CB_T_M inv(CA_T_M): the docking camera pose in the current camera frame."""
    return compose(cb_T_m, invert(ca_T_m))


def robot_motion(
    cb_T_ca: np.ndarray, robot_T_camera: np.ndarray, trained_T_camera: np.ndarray | None = None
) -> np.ndarray:
    """RB_T_RA = RB_T_CB CB_T_CA inv(RA_T_CA): the camera motion moved onto the robot (Eq. 5);
    RA_T_CA (``trained_T_camera``) is the mount the reference was trained with, by default
    the mount now."""
    trained = robot_T_camera if trained_T_camera is None else trained_T_camera
    return compose(robot_T_camera, cb_T_ca, invert(trained))


def docking_transform(
    cb_T_m: np.ndarray,
    ca_T_m: np.ndarray,
    robot_T_camera: np.ndarray,
    trained_T_camera: np.ndarray | None = None,
) -> np.ndarray:
    """RB_T_RA from the marker seen now (CB_T_M), at training (CA_T_M) and the mount (RB_T_CB;
    RA_T_CA when the reference was trained with another)."""
    return robot_motion(camera_motion(cb_T_m, ca_T_m), robot_T_camera, trained_T_camera)


def docking_offset(
    cb_T_m: np.ndarray,
    ca_T_m: np.ndarray,
    robot_T_camera: np.ndarray,
    trained_T_camera: np.ndarray | None = None,
) -> Pose2D:
    """The planar offset of the docking pose in the current robot frame (read off RB_T_RA)."""
    return Pose2D.from_transform(
        docking_transform(cb_T_m, ca_T_m, robot_T_camera, trained_T_camera)
    )


def expected_marker_pose(
    rb_T_ra: np.ndarray,
    ca_T_m: np.ndarray,
    robot_T_camera: np.ndarray,
    trained_T_camera: np.ndarray | None = None,
) -> np.ndarray:
    """CB_T_M that a robot displaced by RB_T_RA would see: Eq. 5 solved for the measurement."""
    trained = robot_T_camera if trained_T_camera is None else trained_T_camera
    return compose(invert(robot_T_camera), rb_T_ra, trained, ca_T_m)
