"""The docking scene: a receiver robot with an upright marker in front of the docking camera.

One scene for the docking tests, the CLI tests and the marker benchmark, so that they all
measure the same thing. World frame = the transmitter's robot frame at the docking position
(RA, REP 103). The camera is the issue's synthetic one (640 x 480, f about 600 px, lens
distortion) on MOUNT, 0.45 m up and looking 30 degrees down: an oblique view pins the marker's
yaw down (a face-on planar target barely shows a small yaw, which becomes millimetres of lateral
error). The marker stands upright, centred on the docking camera's optical axis
DOCK_DISTANCE_M away and facing it; the receiver stands right behind it, its right side (-y)
towards the dock.

Pure computation, like the renderer: scenes, poses and images in and out.
"""

from __future__ import annotations

import math

import numpy as np

from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import Pose2D, compose, invert, make_transform
from tropha_cli.sim.world.render import Marker, RenderTruth, RobotModel, Scene, render
from tropha_cli.vision.boards import ChessboardSpec
from tropha_cli.vision.camera import CameraModel

# The synthetic camera (issue 3, section 4): 640 x 480, f about 600 px, distortion.
CAMERA = CameraModel.from_fov(640, 480, 600.0, dist_coeffs=(-0.12, 0.05, 0.0005, -0.0003, 0.0))
MOUNT = CameraMount(x_m=0.15, y_m=0.0, z_m=0.45, pitch_rad=math.radians(30.0))
MARKER = ChessboardSpec(7, 6, 0.030)
DOCK_DISTANCE_M = 0.5
RECEIVER_SEED = 3
# The receiver's right side stands this far behind the marker plate.
RECEIVER_GAP_M = 0.01
# Blur and sensor noise that move the detected corners by about 0.1 px RMS (issue 3, section 4).
BLUR_PX = 0.8
NOISE_SIGMA = 2.0
# Issue 3, section 4: starting poses up to 400 mm and 45 degrees from the docking pose.
MAX_START_OFFSET_M = 0.400
MAX_START_HEADING_RAD = math.radians(45.0)
# Board x = world -y (right, seen from the dock), y = down, z = into the board (world +x).
_UPRIGHT_FACING_DOCK = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def world_T_camera(robot: Pose2D) -> np.ndarray:
    """The (4, 4) optical-frame pose of the camera of a transmitter standing at ``robot``."""
    return compose(robot.to_transform(), MOUNT.robot_T_camera())


def marker_centre_m() -> np.ndarray:
    """(3,) the marker's centre in the world: DOCK_DISTANCE_M along the docking camera's axis."""
    dock_camera = MOUNT.robot_T_camera()
    return dock_camera[:3, 3] + DOCK_DISTANCE_M * dock_camera[:3, 2]


def world_T_marker(spec: ChessboardSpec = MARKER) -> np.ndarray:
    """The (4, 4) marker pose: upright, centred on the docking camera's axis, facing it."""
    cols, rows = spec.pattern_size
    half = np.array([(cols - 1) / 2, (rows - 1) / 2, 0.0]) * spec.square_m
    return make_transform(_UPRIGHT_FACING_DOCK, marker_centre_m() - _UPRIGHT_FACING_DOCK @ half)


def camera_T_marker(robot: Pose2D, spec: ChessboardSpec = MARKER) -> np.ndarray:
    """The true (4, 4) marker pose in the camera of a transmitter standing at ``robot``."""
    return compose(invert(world_T_camera(robot)), world_T_marker(spec))


def docking_scene(spec: ChessboardSpec = MARKER, *, with_marker: bool = True) -> Scene:
    """The receiver behind the marker (or the same receiver without it: a no-marker scene)."""
    robot = RobotModel.procedural("receiver", RECEIVER_SEED)
    centre = marker_centre_m()
    world_T_robot = Pose2D(
        centre[0] + robot.size_m[1] / 2 + RECEIVER_GAP_M, centre[1], math.pi / 2
    ).to_transform()
    if with_marker:
        board = Marker.chessboard(spec.cols, spec.rows, spec.square_m)
        robot = robot.with_marker(board, invert(world_T_robot) @ world_T_marker(spec))
    return Scene([(robot, world_T_robot)])


def render_dock_view(
    scene: Scene, robot: Pose2D, camera: CameraModel = CAMERA, seed: int = 0
) -> tuple[np.ndarray, RenderTruth]:
    """The BGR image a transmitter at ``robot`` sees of ``scene`` (blur and noise as above)."""
    return render(
        scene, camera, world_T_camera(robot), blur_px=BLUR_PX, noise_sigma=NOISE_SIGMA, seed=seed
    )


def random_start(rng: np.random.Generator) -> Pose2D:
    """A pose drawn uniformly within MAX_START_OFFSET_M and MAX_START_HEADING_RAD of the dock.

    The marker may be out of view from it: callers keep the poses their check accepts.
    """
    r = MAX_START_OFFSET_M * math.sqrt(rng.uniform())
    phi = rng.uniform(-math.pi, math.pi)
    theta = rng.uniform(-MAX_START_HEADING_RAD, MAX_START_HEADING_RAD)
    return Pose2D(r * math.cos(phi), r * math.sin(phi), theta)
