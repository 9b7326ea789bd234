"""Rendered images (the shared docking scene), camera and mount files for the CLI tests."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.sim.world.dock_scene import CAMERA, MARKER, docking_scene, render_dock_view
from tropha_cli.vision.camera import CameraModel
from tropha_cli.vision.camera_file import save_camera_file
from tropha_cli.vision.marker import format_marker_spec

MARKER_SPEC = format_marker_spec(MARKER)
# dock_scene.MOUNT as a user writes it (the dock tests compare offsets with the truth).
MOUNT_TOML = """[mount]
x_mm = 150.0
y_mm = 0.0
z_mm = 450.0
roll_deg = 0.0
pitch_deg = 30.0
yaw_deg = 0.0
"""


def write_view(
    path: Path, robot: Pose2D, camera: CameraModel = CAMERA, seed: int = 0
) -> np.ndarray:
    """Render what the camera of a robot at ``robot`` sees, write it; return camera_T_marker."""
    image, truth = render_dock_view(docking_scene(), robot, camera, seed=seed)
    cv2.imwrite(str(path), image)
    return truth.markers[0].T_camera_marker


def write_blank(path: Path, size: tuple[int, int] = (640, 480)) -> None:
    """An image with no marker: smooth noise."""
    noise = np.random.default_rng(1).integers(0, 256, (size[1], size[0]), dtype=np.uint8)
    cv2.imwrite(str(path), cv2.GaussianBlur(noise, (0, 0), 2.0))


def write_camera(path: Path, camera: CameraModel = CAMERA, file_format: str = "opencv") -> Path:
    """Write ``camera`` as an OpenCV (default) or ROS camera file; return the path."""
    save_camera_file(path, camera, file_format)
    return path


def write_mount(path: Path, text: str = MOUNT_TOML) -> Path:
    path.write_text(text)
    return path
