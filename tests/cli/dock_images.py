"""Rendered images, camera and mount files for the marker and dock CLI tests."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import Pose2D, compose, invert, make_transform
from tropha_cli.sim.render import Marker, RobotModel, Scene, render
from tropha_cli.vision.camera import CameraModel
from tropha_cli.vision.camera_file import save_camera_file

CAMERA = CameraModel.from_fov(640, 480, 600.0, dist_coeffs=(-0.12, 0.05, 0.0005, -0.0003, 0.0))
MOUNT = CameraMount(x_m=0.15, z_m=0.45, pitch_rad=math.radians(30.0))
MARKER_SPEC = "chessboard:7x6:30"
MOUNT_TOML = """[mount]
x_mm = 150.0
y_mm = 0.0
z_mm = 450.0
roll_deg = 0.0
pitch_deg = 30.0
yaw_deg = 0.0
"""
# The docking robot at the world origin; the board upright 0.5 m along its optical axis.
_WORLD_T_CAM = MOUNT.robot_T_camera()
_CENTRE = _WORLD_T_CAM[:3, 3] + 0.5 * _WORLD_T_CAM[:3, 2]
_ROTATION = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
WORLD_T_MARKER = make_transform(
    _ROTATION, _CENTRE - _ROTATION @ np.array([3 * 0.03, 2.5 * 0.03, 0.0])
)


def scene() -> Scene:
    """The receiver robot behind the board."""
    robot = RobotModel.procedural("receiver", 3)
    world_T_robot = Pose2D(_CENTRE[0] + robot.size_m[1] / 2 + 0.01, 0.0, math.pi / 2).to_transform()
    board = Marker.chessboard(7, 6, 0.03)
    return Scene(
        [(robot.with_marker(board, invert(world_T_robot) @ WORLD_T_MARKER), world_T_robot)]
    )


def write_view(
    path: Path, robot: Pose2D, camera: CameraModel = CAMERA, seed: int = 0
) -> np.ndarray:
    """Render what the camera of a robot at ``robot`` sees, write it; return camera_T_marker."""
    world_T_cam = compose(robot.to_transform(), MOUNT.robot_T_camera())
    image, truth = render(scene(), camera, world_T_cam, blur_px=0.8, noise_sigma=2.0, seed=seed)
    cv2.imwrite(str(path), image)
    return truth.markers[0].T_camera_marker


def write_blank(path: Path, size: tuple[int, int] = (640, 480)) -> None:
    """An image with no marker: smooth noise."""
    noise = np.random.default_rng(1).integers(0, 256, (size[1], size[0]), dtype=np.uint8)
    cv2.imwrite(str(path), cv2.GaussianBlur(noise, (0, 0), 2.0))


def write_camera(path: Path, camera: CameraModel = CAMERA) -> Path:
    save_camera_file(path, camera, "opencv")
    return path


def write_mount(path: Path, text: str = MOUNT_TOML) -> Path:
    path.write_text(text)
    return path
