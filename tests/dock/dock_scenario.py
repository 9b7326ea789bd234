"""A docking scene for the tests: camera, mount, marker placement, start poses, observations.

World frame = the robot frame at the docking position (RA). The marker (a 7 x 6 chessboard of
30 mm squares) stands upright in front of the camera, DOCK_DISTANCE_M away, facing it.
Observations come either from projecting the marker corners with noise (fast) or from the
renderer (the real image path: detection + PnP).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from tropha_cli.dock.step import Command, DockConfig, DockState, Done, Move, step
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import Pose2D, compose, invert, make_transform
from tropha_cli.sim.base import SimBase
from tropha_cli.vision.boards import BoardDetection, ChessboardSpec
from tropha_cli.vision.camera import CameraModel
from tropha_cli.vision.marker import MarkerPose, solve_marker_pose

# The synthetic camera: 640 x 480, f about 600 px, with lens distortion.
CAMERA = CameraModel.from_fov(640, 480, 600.0, dist_coeffs=(-0.12, 0.05, 0.0005, -0.0003, 0.0))
# The camera looks down at the upright marker: an oblique view pins the marker's yaw down
# (a face-on planar target barely shows a small yaw, which becomes millimetres of lateral error).
MOUNT = CameraMount(x_m=0.15, y_m=0.0, z_m=0.45, pitch_rad=math.radians(30.0))
SPEC = ChessboardSpec(7, 6, 0.030)
DOCK_DISTANCE_M = 0.5
CORNER_NOISE_PX = 0.1
DETECT_TIMEOUT_MS = 1000.0
# Corners must stay this far inside the image to count as visible (the detector's quiet zone).
VISIBLE_MARGIN_PX = 25.0
MIN_MARKER_DISTANCE_M = 0.3
# Issue 3, section 4: starting poses up to 400 mm and 45 degrees from the docking pose.
MAX_START_OFFSET_M = 0.400
MAX_START_HEADING_RAD = math.radians(45.0)
# Issue 3, section 4: the coils end within 2 mm and 1 degree.
ALIGNED_M = 0.002
ALIGNED_RAD = math.radians(1.0)


def world_T_marker() -> np.ndarray:
    """The marker pose: upright, centred on the docking camera's optical axis, facing it."""
    world_T_cam = MOUNT.robot_T_camera()
    centre = world_T_cam[:3, 3] + DOCK_DISTANCE_M * world_T_cam[:3, 2]
    # Board x = world -y (right, seen from the dock), y = down, z = into the board (+x).
    rotation = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    cols, rows = SPEC.pattern_size
    origin = centre - rotation @ (np.array([(cols - 1) / 2, (rows - 1) / 2, 0.0]) * SPEC.square_m)
    return make_transform(rotation, origin)


WORLD_T_MARKER = world_T_marker()


def camera_T_marker(robot: Pose2D) -> np.ndarray:
    """The true marker pose in the camera of a robot standing at ``robot`` (world frame)."""
    world_T_cam = compose(robot.to_transform(), MOUNT.robot_T_camera())
    return compose(invert(world_T_cam), WORLD_T_MARKER)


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
        r = MAX_START_OFFSET_M * math.sqrt(rng.uniform())
        phi = rng.uniform(-math.pi, math.pi)
        theta = rng.uniform(-MAX_START_HEADING_RAD, MAX_START_HEADING_RAD)
        pose = Pose2D(r * math.cos(phi), r * math.sin(phi), theta)
        if marker_visible(pose):
            return pose, tries
    raise RuntimeError("no visible start pose found")


def projected_observation(robot: Pose2D, rng: np.random.Generator) -> MarkerPose:
    """The marker pose estimated from its true corners plus ~0.1 px noise (no image)."""
    if not marker_visible(robot):
        return MarkerPose(found=False)
    px = project_corners(camera_T_marker(robot))
    noisy = px + rng.normal(0.0, CORNER_NOISE_PX, px.shape)
    ids = np.arange(len(px), dtype=np.int64)
    return solve_marker_pose(BoardDetection(noisy, ids, SPEC.object_points_m), CAMERA)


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
) -> Trial:
    """Train at the dock, start at a random pose, and run the alignment loop to its end."""
    rng = np.random.default_rng(seed)
    trained = observe(Pose2D(), rng)
    assert trained.found and trained.camera_T_marker is not None
    state = DockState(trained.camera_T_marker, MOUNT.robot_T_camera(), config or DockConfig())
    start, _ = sample_start(rng)
    base = SimBase(pose=start, seed=seed + 1_000_003, turn_error_rad=turn_error_rad)
    while True:
        state, command = step(state, observe(base.pose, rng))
        if not isinstance(command, Move):
            return Trial(start, base.pose, state.moves, command)
        base.execute(command.plan)


class RenderedObserver:
    """Observations from rendered images: the receiver robot carries the marker; detect + PnP."""

    BLUR_PX = 0.8
    NOISE_SIGMA = 2.0  # grey levels; with the blur, corners move by about 0.1 px RMS

    def __init__(self, robot_seed: int = 3) -> None:
        from tropha_cli.sim.render import Marker, RobotModel, Scene

        cols, rows = SPEC.pattern_size
        robot = RobotModel.procedural("receiver", robot_seed)
        centre = WORLD_T_MARKER @ np.array(
            [(cols - 1) / 2 * SPEC.square_m, (rows - 1) / 2 * SPEC.square_m, 0, 1]
        )
        # The receiver stands behind the board, its right side (-y) towards the dock.
        world_T_robot = Pose2D(
            centre[0] + robot.size_m[1] / 2 + 0.01, centre[1], math.pi / 2
        ).to_transform()
        robot = robot.with_marker(
            Marker.chessboard(cols, rows, SPEC.square_m), invert(world_T_robot) @ WORLD_T_MARKER
        )
        self.scene = Scene([(robot, world_T_robot)])

    def render(self, robot: Pose2D, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """The grey image seen from ``robot`` and the true camera_T_marker."""
        from tropha_cli.sim.render import render

        world_T_cam = compose(robot.to_transform(), MOUNT.robot_T_camera())
        image, truth = render(
            self.scene,
            CAMERA,
            world_T_cam,
            blur_px=self.BLUR_PX,
            noise_sigma=self.NOISE_SIGMA,
            seed=seed,
        )
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), truth.markers[0].T_camera_marker

    def __call__(self, robot: Pose2D, rng: np.random.Generator) -> MarkerPose:
        from tropha_cli.vision.marker import estimate_marker_pose

        gray, _ = self.render(robot, int(rng.integers(2**31)))
        # A generous detection budget: this measures accuracy, not speed, on a shared machine.
        return estimate_marker_pose(gray, SPEC, CAMERA, timeout_ms=DETECT_TIMEOUT_MS)
