"""Closed-loop docking trials in the shared docking scene (``tropha_cli.sim.world.dock_scene``).

World frame = the robot frame at the docking position (RA). Observations come either from
projecting the marker corners with noise (fast) or from the renderer (the real image path:
detection + PnP). The world always renders with the true camera and mount; the loop may
believe another camera (one calibrated from rendered board views) and another mount (one
off by a degree or a centimetre), as a real robot does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import cv2
import numpy as np

from tropha_cli.dock.procedure.alignment_step import (
    Command,
    DockConfig,
    DockState,
    Done,
    Move,
    step,
)
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.sim.world.base import SimBase
from tropha_cli.sim.world.dock_scene import (
    BLUR_PX,
    CAMERA,
    MOUNT,
    NOISE_SIGMA,
    camera_T_marker,
    docking_scene,
    random_start,
    render_dock_view,
)
from tropha_cli.sim.world.dock_scene import MARKER as SPEC
from tropha_cli.sim.world.prepare import board_views
from tropha_cli.vision.boards import BoardDetection, ChessboardSpec, detect_board
from tropha_cli.vision.calibration import CalibrationView, calibrate
from tropha_cli.vision.camera import CameraModel
from tropha_cli.vision.marker import MarkerPose, estimate_marker_pose, solve_marker_pose

CORNER_NOISE_PX = 0.1
DETECT_TIMEOUT_MS = 1000.0
# Corners must stay this far inside the image to count as visible (the detector's quiet zone).
VISIBLE_MARGIN_PX = 25.0
MIN_MARKER_DISTANCE_M = 0.3
# Issue 3, section 4: the coils end within 2 mm and 1 degree.
ALIGNED_M = 0.002
ALIGNED_RAD = math.radians(1.0)


def project_corners(cam_T_m: np.ndarray) -> np.ndarray:
    """The marker's inner corners in the image: (N, 2) pixels, distortion applied."""
    rvec, _ = cv2.Rodrigues(cam_T_m[:3, :3])
    pts, _ = cv2.projectPoints(
        SPEC.object_points_m, rvec, cam_T_m[:3, 3], CAMERA.camera_matrix, CAMERA.dist_coeffs
    )
    return pts.reshape(-1, 2)


def marker_visible(robot: Pose2D) -> bool:
    """Whether the whole marker is in view, in front and not too close."""
    cam_T_m = camera_T_marker(robot)
    corners_cam = (cam_T_m[:3, :3] @ SPEC.object_points_m.T).T + cam_T_m[:3, 3]
    if np.min(corners_cam[:, 2]) < MIN_MARKER_DISTANCE_M:
        return False
    px = project_corners(cam_T_m)
    w, h = CAMERA.image_size
    m = VISIBLE_MARGIN_PX
    return bool(np.all((px[:, 0] > m) & (px[:, 0] < w - m) & (px[:, 1] > m) & (px[:, 1] < h - m)))


def sample_start(rng: np.random.Generator) -> tuple[Pose2D, int]:
    """A start pose within 400 mm / 45 deg of the dock with the marker in view; and the tries."""
    for tries in range(1, 10_000):
        pose = random_start(rng)
        if marker_visible(pose):
            return pose, tries
    raise RuntimeError("no visible start pose found")


class ProjectedObserver:
    """The marker pose solved with ``camera`` from its true corners plus ~0.1 px noise (no image)."""

    def __init__(self, camera: CameraModel = CAMERA) -> None:
        self.camera = camera

    def __call__(self, robot: Pose2D, rng: np.random.Generator) -> MarkerPose:
        if not marker_visible(robot):
            return MarkerPose(found=False)
        px = project_corners(camera_T_marker(robot))
        noisy = px + rng.normal(0.0, CORNER_NOISE_PX, px.shape)
        ids = np.arange(len(px), dtype=np.int64)
        return solve_marker_pose(BoardDetection(noisy, ids, SPEC.object_points_m), self.camera)


projected_observation = ProjectedObserver()


@dataclass(frozen=True)
class Trial:
    """One closed-loop run: where it started, ended, how many moves, what the loop said."""

    start: Pose2D
    end: Pose2D
    moves: int
    command: Command

    @property
    def aligned(self) -> bool:
        """Done, and truly within 2 mm and 1 degree of the docking pose."""
        return (
            isinstance(self.command, Done)
            and self.end.distance_m <= ALIGNED_M
            and abs(self.end.theta_rad) <= ALIGNED_RAD
        )


Observe = Callable[[Pose2D, np.random.Generator], MarkerPose]


def run_trial(
    seed: int,
    observe: Observe = projected_observation,
    config: DockConfig | None = None,
    turn_error_rad: float = 0.0,
    mount: CameraMount = MOUNT,
) -> Trial:
    """Train at the dock, start at a random pose, and run the alignment loop to its end.

    ``mount`` is the mount the loop believes in (the world renders with MOUNT).
    """
    rng = np.random.default_rng(seed)
    trained = observe(Pose2D(), rng)
    assert trained.found and trained.camera_T_marker is not None
    state = DockState(trained.camera_T_marker, mount.robot_T_camera(), config or DockConfig())
    start, _ = sample_start(rng)
    base = SimBase(pose=start, seed=seed + 1_000_003, turn_error_rad=turn_error_rad)
    while True:
        state, command = step(state, observe(base.pose, rng))
        if not isinstance(command, Move):
            return Trial(start, base.pose, state.moves, command)
        base.execute(command.plan)


class RenderedObserver:
    """Observations from rendered images: the receiver robot carries the marker; detect + PnP.

    Images are rendered with the true CAMERA; the pose is solved with ``camera``.
    """

    def __init__(self, camera: CameraModel = CAMERA) -> None:
        self.scene = docking_scene()
        self.camera = camera

    def __call__(self, robot: Pose2D, rng: np.random.Generator) -> MarkerPose:
        image, _ = render_dock_view(self.scene, robot, seed=int(rng.integers(2**31)))
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        # A generous detection budget: this measures accuracy, not speed, on a shared machine.
        return estimate_marker_pose(gray, SPEC, self.camera, timeout_ms=DETECT_TIMEOUT_MS)


# The calibration board: 9 x 6 inner corners of 25 mm (odd x even: no 180-degree flip).
CALIBRATION_BOARD = ChessboardSpec(9, 6, 0.025)


def calibrated_camera(views: int = 20, seed: int = 0) -> CameraModel:
    """The docking camera as ``tropha calibrate`` would find it from rendered views of a board.

    The board is rendered through the true CAMERA with the docking scene's blur and noise at
    random poses 0.3-0.5 m away, detected and calibrated (5-coefficient model, outlier
    rejection) like real photos: the result is close to CAMERA but not equal to it.
    """
    board = (*CALIBRATION_BOARD.pattern_size, CALIBRATION_BOARD.square_m)
    views_seen = board_views(
        CAMERA, 4 * views, seed, board=board, blur_px=BLUR_PX, noise_sigma=NOISE_SIGMA
    )
    found: list[CalibrationView] = []
    for i, (image, _) in enumerate(views_seen):
        if len(found) == views:
            break
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        detection = detect_board(gray, CALIBRATION_BOARD, timeout_ms=DETECT_TIMEOUT_MS)
        if detection is not None:
            found.append(CalibrationView(f"v{i:03d}", detection, CAMERA.image_size))
    return calibrate(found).camera


def mount_with_error(
    yaw_deg: float = 0.0, x_mm: float = 0.0, y_mm: float = 0.0, pitch_deg: float = 0.0
) -> CameraMount:
    """MOUNT as a mount file would state it with a measuring error of this size."""
    return replace(
        MOUNT,
        x_m=MOUNT.x_m + x_mm / 1000,
        y_m=MOUNT.y_m + y_mm / 1000,
        pitch_rad=MOUNT.pitch_rad + math.radians(pitch_deg),
        yaw_rad=MOUNT.yaw_rad + math.radians(yaw_deg),
    )
