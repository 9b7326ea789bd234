"""Marker specs, detection and pose: against the renderer's ground truth and exact projections."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from tropha_cli.errors import InputError
from tropha_cli.geometry.transforms import (
    compose,
    make_transform,
    rot_x,
    rot_y,
    rot_z,
    rotation_angle_rad,
)
from tropha_cli.sim.world.render import Marker, RobotModel, Scene, render
from tropha_cli.vision.boards import CharucoSpec, ChessboardSpec
from tropha_cli.vision.budgets import IMAGE_FILE_TIMEOUT_MS
from tropha_cli.vision.camera import CameraModel
from tropha_cli.vision.marker import (
    DEFAULT_TIMEOUT_MS,
    AprilTagSpec,
    MarkerSpec,
    estimate_marker_pose,
    format_marker_spec,
    is_symmetric,
    parse_marker_spec,
)

# The synthetic camera: 640 x 480, f about 600 px, lens distortion.
CAMERA = CameraModel.from_fov(640, 480, 600.0, dist_coeffs=(-0.12, 0.05, 0.0005, -0.0003, 0.0))
# Blur and noise that move the detected corners by about 0.1 px RMS (checked below).
BLUR_PX = 0.8
NOISE_SIGMA = 2.0


# --- specs -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, expected",
    [
        ("chessboard:7x6:20", ChessboardSpec(7, 6, 0.020)),
        ("Chessboard:9X6:25.5", ChessboardSpec(9, 6, 0.0255)),
        ("charuco:5x7:30:22", CharucoSpec(5, 7, 0.030, 0.022, "DICT_4X4_50")),
        ("charuco:5x7:30:22:5x5_100", CharucoSpec(5, 7, 0.030, 0.022, "DICT_5X5_100")),
        ("apriltag:36h11:3:80", AprilTagSpec("36h11", 3, 0.080)),
        ("apriltag:tag16h5:0:50", AprilTagSpec("16h5", 0, 0.050)),
    ],
)
def test_specs_parse_and_format_back(text: str, expected: MarkerSpec) -> None:
    spec = parse_marker_spec(text)
    assert spec == expected
    assert parse_marker_spec(format_marker_spec(spec)) == spec


@pytest.mark.parametrize(
    "text, words",
    [
        ("chessboard:7x6", "does not parse as a marker spec"),
        ("chessboard:7by6:20", "COLSxROWS"),
        ("chessboard:1x6:20", "at least 2 x 2"),
        ("chessboard:7x6:-3", "positive"),
        ("chessboard:7x6:abc", "abc"),
        ("charuco:5x7:30:40", "smaller than the square"),
        ("charuco:5x7:30:22:DICT_NOPE", "DICT_NOPE"),
        ("apriltag:36h12:1:80", "unknown AprilTag family"),
        ("apriltag:36h11:999:80", "outside 0..586"),
        ("qrcode:1:2", "does not parse as a marker spec"),
    ],
)
def test_bad_specs_say_what_and_how(text: str, words: str) -> None:
    with pytest.raises(InputError) as err:
        parse_marker_spec(text)
    assert text in err.value.message and words in err.value.message
    assert err.value.hint and "chessboard:7x6:20" in err.value.hint


def test_symmetric_boards_are_flagged() -> None:
    assert not is_symmetric(ChessboardSpec(7, 6, 0.02))
    assert is_symmetric(ChessboardSpec(8, 6, 0.02))
    assert not is_symmetric(AprilTagSpec("36h11", 1, 0.05))


# --- rendered boards ---------------------------------------------------------------------------


def board_scene(marker: Marker) -> tuple[Scene, np.ndarray]:
    """A receiver carrying ``marker`` on a plate in front of its right side; world_T_marker."""
    robot = RobotModel.procedural("receiver", 3)
    # Marker x = world x, y = world down, z = x cross y = world +y (into the robot's side).
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    world_T_marker = make_transform(rotation, (-0.1, -robot.size_m[1] / 2 - 0.01, 0.35))
    return Scene([(robot.with_marker(marker, world_T_marker), np.eye(4))]), world_T_marker


def view_of(
    centre_m: np.ndarray, distance_m: float, view_deg: float, rng: np.random.Generator
) -> np.ndarray:
    """marker_T_camera looking at ``centre_m`` from ``view_deg`` off the board normal."""
    view = math.radians(view_deg)
    azimuth = rng.uniform(-math.pi, math.pi)
    direction = np.array(
        [math.sin(view) * math.cos(azimuth), math.sin(view) * math.sin(azimuth), -math.cos(view)]
    )
    forward = -direction
    right = np.cross([0.0, 1.0, 0.0], forward)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    # Roll the camera a little and aim off-centre, so the board is not always mid-image.
    aim = (
        rot_z(rng.uniform(-0.3, 0.3))
        @ rot_x(rng.uniform(-0.12, 0.12))
        @ rot_y(rng.uniform(-0.15, 0.15))
    )
    return make_transform(
        np.column_stack([right, down, forward]) @ aim, centre_m + distance_m * direction
    )


def board_centre(marker: Marker) -> np.ndarray:
    return marker.object_points_m.mean(axis=0)


def pose_errors(
    marker: Marker,
    spec: MarkerSpec,
    count: int,
    seed: int,
    blur_px: float = BLUR_PX,
    noise_sigma: float = NOISE_SIGMA,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotation (deg), position (mm) and corner (px RMS) errors over random views at 0.5 m."""
    scene, world_T_marker = board_scene(marker)
    rng = np.random.default_rng(seed)
    rot_deg: list[float] = []
    pos_mm: list[float] = []
    corner_px: list[float] = []
    while len(rot_deg) < count:
        marker_T_cam = view_of(board_centre(marker), 0.5, rng.uniform(0.0, 45.0), rng)
        image, truth = render(
            scene,
            CAMERA,
            world_T_marker @ marker_T_cam,
            blur_px=blur_px,
            noise_sigma=noise_sigma,
            seed=len(rot_deg),
        )
        if not truth.markers[0].visible:
            continue
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        pose = estimate_marker_pose(gray, spec, CAMERA, timeout_ms=1000.0)
        assert pose.found, f"marker not found in view {len(rot_deg)}"
        true_T = truth.markers[0].T_camera_marker
        rot_deg.append(math.degrees(rotation_angle_rad(pose.rotation.T @ true_T[:3, :3])))
        pos_mm.append(float(np.linalg.norm(pose.translation_m - true_T[:3, 3])) * 1000)
        if pose.corners_px is not None and len(pose.corners_px) == len(truth.markers[0].corners_px):
            diff = pose.corners_px - truth.markers[0].corners_px
            corner_px.append(float(np.sqrt(np.mean(np.sum(diff**2, axis=1)))))
    return np.array(rot_deg), np.array(pos_mm), np.array(corner_px)


@pytest.mark.parametrize("blur_px, noise_sigma", [(BLUR_PX, NOISE_SIGMA), (1.5, 8.0)])
def test_chessboard_pose_at_half_a_metre(blur_px: float, noise_sigma: float) -> None:
    # Issue 3, section 4: position error < 1 mm and rotation error < 0.3 deg at the 95th
    # percentile at 0.5 m. Board: 7 x 6 inner corners, 20 mm squares, views 0-45 deg off-normal.
    # The second case is harsher than the issue's ~0.1 px corner noise (about 0.12 px RMS).
    spec = parse_marker_spec("chessboard:7x6:20")
    marker = Marker.chessboard(7, 6, 0.020)
    rot_deg, pos_mm, corner_px = pose_errors(marker, spec, 60, 1, blur_px, noise_sigma)
    print(
        f"chessboard 7x6:20 at 0.5 m, blur {blur_px} px, noise {noise_sigma}: rotation p95 {np.percentile(rot_deg, 95):.3f} deg, "
        f"position p95 {np.percentile(pos_mm, 95):.3f} mm, corners {np.mean(corner_px):.3f} px RMS"
    )
    assert 0.03 < np.mean(corner_px) < 0.3  # the noise is really there
    assert np.percentile(pos_mm, 95) < 1.0
    assert np.percentile(rot_deg, 95) < 0.3


def test_charuco_pose() -> None:
    marker = Marker.charuco(5, 7, 0.030, 0.022)
    rot_deg, pos_mm, _ = pose_errors(marker, CharucoSpec(5, 7, 0.030, 0.022), 8, 2)
    assert np.max(pos_mm) < 2.0 and np.max(rot_deg) < 0.5


def test_corner_order_survives_an_upside_down_camera() -> None:
    # The same board seen with the camera rolled 180 degrees: corner 0 must stay the same
    # physical corner, or the pose would flip by 180 degrees about the board normal.
    marker = Marker.chessboard(7, 6, 0.030)
    scene, world_T_marker = board_scene(marker)
    rng = np.random.default_rng(3)
    marker_T_cam = view_of(board_centre(marker), 0.5, 20.0, rng)
    for roll in (0.0, math.pi):
        cam = compose(world_T_marker, marker_T_cam, make_transform(rot_z(roll), np.zeros(3)))
        image, truth = render(scene, CAMERA, cam, blur_px=BLUR_PX, noise_sigma=NOISE_SIGMA)
        pose = estimate_marker_pose(
            cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), ChessboardSpec(7, 6, 0.03), CAMERA
        )
        error = math.degrees(
            rotation_angle_rad(pose.rotation.T @ truth.markers[0].T_camera_marker[:3, :3])
        )
        assert error < 0.5, f"roll {roll}: rotation off by {error:.1f} deg"


def test_no_marker_is_a_clean_result() -> None:
    marker = Marker.chessboard(7, 6, 0.030)
    scene, world_T_marker = board_scene(marker)
    # Look at the receiver from behind: the board faces away.
    behind = compose(
        world_T_marker, make_transform(rot_y(math.pi), board_centre(marker) + [0, 0, 0.8])
    )
    image, truth = render(scene, CAMERA, behind, blur_px=BLUR_PX, noise_sigma=NOISE_SIGMA)
    assert not truth.markers[0].visible
    pose = estimate_marker_pose(
        cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), ChessboardSpec(7, 6, 0.03), CAMERA
    )
    # The search ran to its end: this is "no marker", not "no time".
    assert not pose.found and pose.to_json() == {"found": False, "timed_out": False}
    noise = np.random.default_rng(0).integers(0, 256, (480, 640), dtype=np.uint8)
    assert not estimate_marker_pose(noise, ChessboardSpec(7, 6, 0.03), CAMERA).found


def test_a_search_cut_short_says_so(monkeypatch: pytest.MonkeyPatch) -> None:
    # A view the quick quad detector misses (made so here; Bouguet's Image1 is a real one):
    # only the slower sector-based stage finds it, and at 640 x 480 it does not fit in 80 ms.
    marker = Marker.chessboard(7, 6, 0.030)
    scene, world_T_marker = board_scene(marker)
    marker_T_cam = view_of(board_centre(marker), 0.5, 20.0, np.random.default_rng(5))
    image, truth = render(
        scene, CAMERA, world_T_marker @ marker_T_cam, blur_px=BLUR_PX, noise_sigma=NOISE_SIGMA
    )
    assert truth.markers[0].visible
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    spec = ChessboardSpec(7, 6, 0.03)
    monkeypatch.setattr(cv2, "findChessboardCorners", lambda *a, **k: (False, None))
    short = estimate_marker_pose(gray, spec, CAMERA, timeout_ms=DEFAULT_TIMEOUT_MS)
    assert not short.found and short.timed_out
    assert short.to_json() == {"found": False, "timed_out": True}
    whole = estimate_marker_pose(gray, spec, CAMERA, timeout_ms=IMAGE_FILE_TIMEOUT_MS)
    assert whole.found and not whole.timed_out
    # 500 ms fits both slower stages; a clock that has used them up first: cut short too.
    seconds = iter(range(1000))
    late = estimate_marker_pose(
        gray, spec, CAMERA, timeout_ms=500.0, clock=lambda: float(next(seconds))
    )
    assert not late.found and late.timed_out


# --- AprilTag (exact synthetic images: a tag warped by a known homography) ---------------------


def tag_image(
    tag_id: int, size_m: float, camera_T_tag: np.ndarray, family: str = "DICT_APRILTAG_36h11"
) -> np.ndarray:
    """A grey image of one AprilTag at camera_T_tag (no distortion), white around its border."""
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, family))
    cells = 10  # 8 cells of tag (6 data + black border) + one white cell each side
    px_per_cell = 40
    tag = cv2.aruco.generateImageMarker(dictionary, tag_id, 8 * px_per_cell)
    canvas = np.full((cells * px_per_cell, cells * px_per_cell), 255, np.uint8)
    canvas[px_per_cell:-px_per_cell, px_per_cell:-px_per_cell] = tag
    metres_per_px = size_m / (8 * px_per_cell)
    # texture pixel (u, v) -> tag plane (x, y), the tag centre at the origin (pixel centres).
    centre_px = (cells * px_per_cell - 1) / 2
    plane_from_tex = np.array(
        [
            [metres_per_px, 0, -centre_px * metres_per_px],
            [0, metres_per_px, -centre_px * metres_per_px],
            [0, 0, 1],
        ]
    )
    r, t = camera_T_tag[:3, :3], camera_T_tag[:3, 3]
    homography = CAMERA.camera_matrix @ np.column_stack([r[:, 0], r[:, 1], t]) @ plane_from_tex
    image = cv2.warpPerspective(
        canvas, homography, CAMERA.image_size, flags=cv2.INTER_LINEAR, borderValue=128
    )
    return cv2.GaussianBlur(image, (0, 0), BLUR_PX)


def test_apriltag_pose_and_id() -> None:
    pinhole = CameraModel(CAMERA.camera_matrix, np.zeros(5), CAMERA.image_size)
    camera_T_tag = make_transform(
        rot_y(math.radians(35)) @ rot_x(math.radians(-15)), (0.03, -0.02, 0.5)
    )
    image = tag_image(7, 0.08, camera_T_tag)
    pose = estimate_marker_pose(image, parse_marker_spec("apriltag:36h11:7:80"), pinhole)
    assert pose.found
    assert np.linalg.norm(pose.translation_m - camera_T_tag[:3, 3]) < 0.003
    assert math.degrees(rotation_angle_rad(pose.rotation.T @ camera_T_tag[:3, :3])) < 1.5
    # Another id or family is not this tag.
    assert not estimate_marker_pose(image, parse_marker_spec("apriltag:36h11:8:80"), pinhole).found


def test_face_on_small_tag_is_ambiguous_oblique_board_is_not() -> None:
    pinhole = CameraModel(CAMERA.camera_matrix, np.zeros(5), CAMERA.image_size)
    far_face_on = make_transform(np.eye(3), (0.0, 0.0, 1.5))
    pose = estimate_marker_pose(
        tag_image(3, 0.05, far_face_on), parse_marker_spec("apriltag:36h11:3:50"), pinhole
    )
    assert pose.found and pose.ambiguous and pose.alternative_T_marker is not None
    marker = Marker.chessboard(7, 6, 0.030)
    scene, world_T_marker = board_scene(marker)
    oblique = view_of(board_centre(marker), 0.5, 35.0, np.random.default_rng(4))
    image, _ = render(
        scene, CAMERA, world_T_marker @ oblique, blur_px=BLUR_PX, noise_sigma=NOISE_SIGMA
    )
    board = estimate_marker_pose(
        cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), ChessboardSpec(7, 6, 0.03), CAMERA
    )
    assert board.found and not board.ambiguous and board.ambiguity_ratio > 10


# --- real images with published poses ----------------------------------------------------------

# Bouguet's Camera Calibration Toolbox, first example (data/calib/bouguet/REFERENCE.md): his
# intrinsics (fc, cc, kc) and extrinsics of images 1 and 20 (omc Rodrigues, Tc mm).
BOUGUET_CAMERA = CameraModel(
    np.array(
        [
            [657.462902987407, 0, 303.136648967949],
            [0, 657.946729179114, 242.569349480213],
            [0, 0, 1],
        ]
    ),
    np.array([-0.254025425598, 0.121433037265, -0.000208645993, 0.000019419183, 0.0]),
    (640, 480),
)
BOUGUET_EXTRINSICS = {
    1: ((1.654927, 1.651990, -0.669406), (-177.7722, -83.87717, 853.1470)),
    20: ((1.895969, 1.593180, 1.471967), (-143.9592, -88.00889, 396.3770)),
}


@pytest.mark.realdata
@pytest.mark.parametrize("image", sorted(BOUGUET_EXTRINSICS))
def test_pose_matches_bouguets_published_extrinsics(real_data, image: int) -> None:
    gray = cv2.imread(
        str(real_data / "calib" / "bouguet" / f"Image{image}.tif"), cv2.IMREAD_GRAYSCALE
    )
    assert gray is not None
    spec = parse_marker_spec("chessboard:13x12:30")
    pose = estimate_marker_pose(gray, spec, BOUGUET_CAMERA, timeout_ms=5000.0)
    assert pose.found
    omc, tc_mm = BOUGUET_EXTRINSICS[image]
    rotation, _ = cv2.Rodrigues(np.array(omc))
    # Bouguet's grid runs 12 corners along his x: compare the corners as point sets in the
    # camera frame (independent of how each tool names the board axes) and the board normal.
    ys, xs = np.mgrid[0:13, 0:12]
    his_points = np.stack([xs.ravel() * 30.0, ys.ravel() * 30.0, np.zeros(xs.size)], axis=1)
    his = his_points @ rotation.T + np.array(tc_mm)
    ours = (spec.object_points_m @ pose.rotation.T + pose.translation_m) * 1000
    nearest_mm = np.linalg.norm(ours[:, None, :] - his[None, :, :], axis=2).min(axis=1)
    normal_deg = math.degrees(math.acos(min(1.0, abs(float(rotation[:, 2] @ pose.rotation[:, 2])))))
    print(f"Image{image}: corners within {nearest_mm.max():.3f} mm, normal {normal_deg:.3f} deg")
    assert nearest_mm.max() < 1.0  # at 0.4-0.85 m
    assert normal_deg < 0.2
    np.testing.assert_allclose(pose.translation_m * 1000, tc_mm, atol=1.0)  # same origin corner


@pytest.mark.realdata
@pytest.mark.parametrize("image", [1, 12])
def test_a_part_of_a_larger_board_is_no_marker(real_data, image: int) -> None:
    # A 12x12 part of Bouguet's 13x12 board would give a pose one square off; the classic
    # detector finds that part (checked), the marker search must not report it.
    gray = cv2.imread(
        str(real_data / "calib" / "bouguet" / f"Image{image}.tif"), cv2.IMREAD_GRAYSCALE
    )
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    assert cv2.findChessboardCorners(gray, (12, 12), flags=flags)[0]
    spec = parse_marker_spec("chessboard:12x12:30")
    assert not estimate_marker_pose(gray, spec, BOUGUET_CAMERA, timeout_ms=5000.0).found
    whole = parse_marker_spec("chessboard:13x12:30")
    assert estimate_marker_pose(gray, whole, BOUGUET_CAMERA, timeout_ms=5000.0).found


@pytest.mark.realdata
def test_bouguets_image1_needs_more_than_a_frame_budget(real_data) -> None:
    # Issue 9, section 3: with a live frame's 80 ms this board is not found; that must read as
    # "cut short", and an image file's budget finds it.
    gray = cv2.imread(str(real_data / "calib" / "bouguet" / "Image1.tif"), cv2.IMREAD_GRAYSCALE)
    spec = parse_marker_spec("chessboard:13x12:30")
    short = estimate_marker_pose(gray, spec, BOUGUET_CAMERA, timeout_ms=DEFAULT_TIMEOUT_MS)
    assert not short.found and short.timed_out
    whole = estimate_marker_pose(gray, spec, BOUGUET_CAMERA, timeout_ms=IMAGE_FILE_TIMEOUT_MS)
    assert whole.found and not whole.timed_out
