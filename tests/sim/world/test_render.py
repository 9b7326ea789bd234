"""The scene renderer: ground truth against OpenCV's detectors, determinism, conventions."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from tropha_cli.sim.world.render import (
    Marker,
    RobotModel,
    Scene,
    camera_pose_for_view,
    pose_matrix,
    render,
    render_view,
)
from tropha_cli.vision.camera import CameraModel

# Barrel distortion of a typical small wide-angle webcam (k1, k2, p1, p2, k3).
DIST = (-0.28, 0.09, 0.0012, -0.0008, -0.01)
SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
# Inner corners of the test chessboard: odd x even, so the detector's corner order is unique.
COLS, ROWS = 7, 6


@pytest.fixture(scope="module")
def camera() -> CameraModel:
    return CameraModel.from_fov(640, 480, 520.0, dist_coeffs=DIST)


@pytest.fixture(scope="module")
def pinhole() -> CameraModel:
    return CameraModel.from_fov(640, 480, 520.0)


def with_board(robot: RobotModel, side: str, fill: float = 0.85) -> RobotModel:
    """The robot with a 7 x 6 chessboard as large as fits the side (10 x 9 squares with margin)."""
    index, clear_h = robot.sides[side]
    width_m = float(robot.faces[index].polygon_st_m[:, 0].max())
    marker = Marker.chessboard(COLS, ROWS, fill * min(width_m / (COLS + 3), clear_h / (ROWS + 3)))
    return robot.with_marker(marker, robot.board_pose(marker, side))


def detect_chessboard(image: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """Sub-pixel chessboard corners (N, 2) in OpenCV's order, or None."""
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    found, corners = cv2.findChessboardCorners(gray, pattern)
    if not found:
        return None
    # Half window 3: the boards here have squares >= 10 px; a window reaching the next corner
    # would bias the result.
    corners = cv2.cornerSubPix(gray, corners, (3, 3), (-1, -1), SUBPIX)
    return corners.reshape(-1, 2).astype(np.float64)


@pytest.fixture(scope="module")
def robot_with_board() -> RobotModel:
    return with_board(RobotModel.procedural("R1", 6), "right")


def test_pose_matrix_builds_homogeneous_transform() -> None:
    rot = cv2.Rodrigues(np.array([0.1, -0.2, 0.3]))[0]
    m = pose_matrix(rot, np.array([1.0, 2.0, 3.0]))
    assert m.shape == (4, 4)
    np.testing.assert_allclose(m[:3, :3], rot)
    np.testing.assert_allclose(m @ [0, 0, 0, 1], [1, 2, 3, 1])
    with pytest.raises(ValueError):
        pose_matrix(np.eye(3), np.zeros(2))


def test_distortion_map_inverts_project_points(camera: CameraModel) -> None:
    """Rendered content sits where projectPoints puts it: the map is its inverse to < 0.05 px."""
    from tropha_cli.sim.world.render import _camera_view

    view = _camera_view(camera)
    assert view.maps_linear is not None
    map_x, map_y = cv2.convertMaps(*view.maps_linear, cv2.CV_32FC1)
    rng = np.random.default_rng(7)
    # Points across the whole field of view, corners included, 0.3..3 m away.
    ray = np.stack(
        [rng.uniform(-0.6, 0.6, 500), rng.uniform(-0.45, 0.45, 500), np.ones(500)], axis=1
    )
    points = ray * rng.uniform(0.3, 3.0, (500, 1))
    px, _ = cv2.projectPoints(
        points, np.zeros(3), np.zeros(3), camera.camera_matrix, camera.dist_coeffs
    )
    px = px.reshape(-1, 2)
    w, h = camera.image_size
    keep = (px[:, 0] >= 0) & (px[:, 0] <= w - 1) & (px[:, 1] >= 0) & (px[:, 1] <= h - 1)
    assert keep.sum() > 300
    px, points = px[keep], points[keep]
    sampled = np.stack(
        [
            cv2.remap(
                m, px[:, :1].astype(np.float32), px[:, 1:].astype(np.float32), cv2.INTER_LINEAR
            ).ravel()
            for m in (map_x, map_y)
        ],
        axis=1,
    )
    canvas = points @ view.canvas_matrix.T
    expected = canvas[:, :2] / canvas[:, 2:]
    # convertMaps' fixed-point maps store 1/32 px: up to 1/64 px rounding, plus interpolation.
    assert np.abs(sampled - expected).max() < 0.05


@pytest.mark.parametrize(
    "angle_deg, distance_m", [(0.0, 0.6), (25.0, 0.55), (-35.0, 0.6), (10.0, 0.9)]
)
def test_chessboard_truth_matches_detection_with_distortion(
    robot_with_board: RobotModel, camera: CameraModel, angle_deg: float, distance_m: float
) -> None:
    image, truth = render_view(robot_with_board, angle_deg, camera, distance_m=distance_m)
    marker = truth.markers[0]
    assert marker.visible
    found = detect_chessboard(image, marker.marker.pattern_size)
    assert found is not None, "chessboard not detected"
    err = np.linalg.norm(found - marker.corners_px, axis=1)
    assert err.max() < 0.3
    assert err.mean() < 0.12


def test_chessboard_truth_rms_over_a_sweep_is_below_0_1_px(
    robot_with_board: RobotModel, camera: CameraModel
) -> None:
    """Sub-0.1 px consistency: RMS corner error over 15 clean views with distortion."""
    errors = []
    for angle in (-40.0, -20.0, 0.0, 20.0, 40.0):
        for distance in (0.45, 0.6, 0.9):
            image, truth = render_view(robot_with_board, angle, camera, distance_m=distance)
            found = detect_chessboard(image, (COLS, ROWS))
            assert found is not None, (angle, distance)
            errors.append(np.linalg.norm(found - truth.markers[0].corners_px, axis=1))
    err = np.concatenate(errors)
    assert err.max() < 0.3
    assert np.sqrt(np.mean(err**2)) < 0.1


@pytest.mark.parametrize("roll_deg", [90.0, 180.0, 270.0])
def test_chessboard_first_corner_is_view_independent(
    robot_with_board: RobotModel, camera: CameraModel, roll_deg: float
) -> None:
    """Rolling the camera about its axis does not change which corner OpenCV reports first."""
    pose = camera_pose_for_view(5.0, 0.55)
    roll = np.eye(4)
    roll[:3, :3] = cv2.Rodrigues(np.array([0.0, 0.0, math.radians(roll_deg)]))[0]
    scene = Scene([(robot_with_board, np.eye(4))])
    image, truth = render(scene, camera, pose @ roll)
    found = detect_chessboard(image, truth.markers[0].marker.pattern_size)
    assert found is not None
    assert np.linalg.norm(found - truth.markers[0].corners_px, axis=1).max() < 0.3


def test_pnp_on_detected_corners_recovers_marker_pose(
    robot_with_board: RobotModel, camera: CameraModel
) -> None:
    image, truth = render_view(robot_with_board, 15.0, camera, distance_m=0.6)
    marker = truth.markers[0]
    found = detect_chessboard(image, marker.marker.pattern_size)
    assert found is not None
    ok, rvec, tvec = cv2.solvePnP(
        marker.marker.object_points_m, found, camera.camera_matrix, camera.dist_coeffs
    )
    assert ok
    np.testing.assert_allclose(tvec.ravel(), marker.T_camera_marker[:3, 3], atol=2e-3)
    rot = cv2.Rodrigues(rvec)[0]
    angle = np.degrees(
        np.arccos(np.clip((np.trace(rot.T @ marker.T_camera_marker[:3, :3]) - 1) / 2, -1, 1))
    )
    assert angle < 0.5


def test_charuco_truth_matches_detection(camera: CameraModel) -> None:
    robot = RobotModel.procedural("R2", 14)
    index, clear_h = robot.sides["right"]
    width_m = float(robot.faces[index].polygon_st_m[:, 0].max())
    # 5 x 4 squares plus half a square of margin on each side.
    square = 0.85 * min(width_m / 6, clear_h / 5)
    marker = Marker.charuco(5, 4, square, 0.7 * square)
    robot = robot.with_marker(marker, robot.board_pose(marker, "right"))
    image, truth = render_view(robot, 10.0, camera, distance_m=0.55)
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    assert marker.board is not None
    detector = cv2.aruco.CharucoDetector(marker.board)
    corners, ids, _, _ = detector.detectBoard(gray)
    assert ids is not None and len(ids) >= 8
    expected = truth.markers[0].corners_px[ids.ravel()]
    err = np.linalg.norm(corners.reshape(-1, 2) - expected, axis=1)
    assert err.max() < 0.3
    assert marker.object_points_m.shape == (12, 3)
    np.testing.assert_allclose(marker.object_points_m[0], [square, square, 0.0])


def test_render_is_deterministic_for_a_seed(
    robot_with_board: RobotModel, camera: CameraModel
) -> None:
    a, truth_a = render_view(robot_with_board, 30.0, camera, seed=4, blur_px=0.8, noise_sigma=3.0)
    b, truth_b = render_view(robot_with_board, 30.0, camera, seed=4, blur_px=0.8, noise_sigma=3.0)
    c, _ = render_view(robot_with_board, 30.0, camera, seed=5, blur_px=0.8, noise_sigma=3.0)
    assert a.shape == (480, 640, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b)
    np.testing.assert_array_equal(truth_a.markers[0].corners_px, truth_b.markers[0].corners_px)
    assert not np.array_equal(a, c)
    # The noise has the requested strength: seeds differ by two independent noise draws.
    diff = a.astype(np.float64) - c.astype(np.float64)
    assert 3.0 < diff.std() < 5.5


def test_procedural_robots_are_seeded(pinhole: CameraModel) -> None:
    a1, truth_a = render_view(RobotModel.procedural("A", 11), 45.0, pinhole)
    a2, _ = render_view(RobotModel.procedural("A", 11), 45.0, pinhole)
    b, truth_b = render_view(RobotModel.procedural("A", 12), 45.0, pinhole)
    assert np.array_equal(a1, a2)
    robots = (truth_a.labels == 0) | (truth_b.labels == 0)
    assert np.abs(a1.astype(int) - b.astype(int))[robots].mean() > 20


@pytest.mark.parametrize("seed", range(8))
def test_procedural_robot_dimensions(seed: int) -> None:
    robot = RobotModel.procedural(f"R{seed}", seed)
    length, width, height = robot.size_m
    assert 0.3 <= length <= 0.6
    assert 0.15 <= width <= 0.5
    assert 0.1 <= height <= 0.6
    z = np.concatenate([f.vertices_m[:, 2] for f in robot.faces])
    assert z.min() >= -1e-9  # nothing below the floor
    assert z.max() == pytest.approx(height)


def test_camera_pose_for_view_follows_the_bank_convention() -> None:
    for angle in (0.0, 45.0, 90.0, 200.0):
        pose = camera_pose_for_view(angle, 1.2, height_m=0.3, target_height_m=0.1)
        a = math.radians(angle)
        np.testing.assert_allclose(
            pose[:3, 3], [1.2 * math.sin(a), -1.2 * math.cos(a), 0.3], atol=1e-12
        )
        rot = pose[:3, :3]
        np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
        assert np.linalg.det(rot) == pytest.approx(1.0)
        # The optical axis (z) points at the target; image x is horizontal, image y points down.
        to_target = np.array([0.0, 0.0, 0.1]) - pose[:3, 3]
        np.testing.assert_allclose(rot[:, 2], to_target / np.linalg.norm(to_target), atol=1e-12)
        assert abs(rot[2, 0]) < 1e-12 and rot[2, 1] < 0


def test_angle_90_sees_the_front_and_0_the_right_side(pinhole: CameraModel) -> None:
    robot = with_board(with_board(RobotModel.procedural("R3", 21), "front"), "right")
    seen = {}
    for angle in (0.0, 90.0, 180.0, 270.0):
        _, truth = render_view(robot, angle, pinhole)
        seen[angle] = [m.visible for m in truth.markers]
        assert (truth.labels == 0).sum() > 2000  # the robot is in view
    assert seen[90.0] == [True, False]
    assert seen[0.0] == [False, True]
    assert seen[180.0] == [False, False]
    assert seen[270.0] == [False, False]


def test_occluded_marker_is_not_visible(robot_with_board: RobotModel, pinhole: CameraModel) -> None:
    pose = camera_pose_for_view(0.0, 1.2)
    alone = Scene([(robot_with_board, np.eye(4))])
    _, truth = render(alone, pinhole, pose)
    assert truth.markers[0].visible
    # A second robot half-way between the camera and the board hides it.
    blocker = pose_matrix(np.eye(3), np.array([0.0, -0.6, 0.0]))
    blocked = Scene([(robot_with_board, np.eye(4)), (RobotModel.procedural("B", 2), blocker)])
    _, truth = render(blocked, pinhole, pose)
    assert not truth.markers[0].visible
    assert truth.markers[0].corners_visible.sum() < truth.markers[0].corners_visible.size
    assert (truth.labels == 1).sum() > (truth.labels == 0).sum()


def _robot_pixels_mirrored(
    robot: RobotModel, camera: CameraModel, angle: float
) -> tuple[float, float]:
    """Mean grey difference between view a and mirrored view 180 - a, and the mask agreement."""
    # A light in the x-z plane is its own mirror image, so shading stays mirror-consistent.
    light = (0.5, 0.0, 1.0)
    views = []
    for a in (angle, 180.0 - angle):
        scene = Scene([(robot, np.eye(4))], floor=False, light_dir=light)
        image, truth = render(scene, camera, camera_pose_for_view(a, 1.0))
        views.append((image, truth.labels == 0))
    (img_a, mask_a), (img_b, mask_b) = views
    img_a, mask_a = img_a[:, ::-1], mask_a[:, ::-1]
    both = mask_a & mask_b
    agreement = both.sum() / max(1, (mask_a | mask_b).sum())
    diff = np.abs(img_a.astype(np.float64) - img_b.astype(np.float64))[both].mean()
    return float(diff), float(agreement)


def test_symmetric_robot_views_are_mirror_images(pinhole: CameraModel) -> None:
    """Mirror symmetry across x-z maps viewpoint a to 180 - a and flips the image left-right."""
    symmetric = RobotModel.procedural("S", 8, symmetric=True)
    asymmetric = RobotModel.procedural("A", 8)
    for angle in (20.0, 60.0):
        diff, agreement = _robot_pixels_mirrored(symmetric, pinhole, angle)
        assert agreement > 0.98
        assert diff < 4.0
    diff_asym, _ = _robot_pixels_mirrored(asymmetric, pinhole, 20.0)
    assert diff_asym > 4 * max(diff, 1.0)


def test_plain_robots_have_few_features(pinhole: CameraModel) -> None:
    sift = cv2.SIFT_create()  # type: ignore[attr-defined]
    counts = {}
    for plain in (False, True):
        image, _ = render_view(
            RobotModel.procedural("P", 4, plain=plain), 30.0, pinhole, distance_m=0.9
        )
        counts[plain] = len(sift.detect(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), None))
    assert counts[False] > 150
    assert counts[True] < counts[False] / 3


def test_near_plane_clipping_and_looking_away(pinhole: CameraModel) -> None:
    robot = RobotModel.procedural("C", 1)
    # Camera inside the robot's bounding box area, at floor level looking across it.
    pose = camera_pose_for_view(0.0, 0.05, height_m=0.06, target_height_m=0.06)
    image, truth = render(Scene([(robot, np.eye(4))]), pinhole, pose)
    assert image.shape == (480, 640, 3)
    # Looking straight away from the robot: only floor and backdrop.
    away = camera_pose_for_view(0.0, 1.2) @ pose_matrix(
        cv2.Rodrigues(np.array([0.0, math.pi, 0.0]))[0], np.zeros(3)
    )
    _, truth = render(Scene([(robot, np.eye(4))]), pinhole, away)
    assert (truth.labels == 0).sum() == 0


def test_marker_validation() -> None:
    with pytest.raises(ValueError, match="ambiguous"):
        Marker.chessboard(6, 6, 0.02)
    with pytest.raises(ValueError):
        Marker.charuco(5, 4, 0.02, 0.03)
    board = Marker.chessboard(COLS, ROWS, 0.02)
    assert board.object_points_m.shape == (COLS * ROWS, 3)
    np.testing.assert_allclose(board.object_points_m[1], [0.02, 0.0, 0.0])
    np.testing.assert_allclose(board.object_points_m[COLS], [0.0, 0.02, 0.0])


def test_noise_does_not_depend_on_earlier_renders(
    robot_with_board: RobotModel, pinhole: CameraModel
) -> None:
    import tropha_cli.sim.world.render as render_module

    first, _ = render_view(robot_with_board, 0.0, pinhole, seed=9, noise_sigma=4.0)
    render_module._noise_pool = None
    small = CameraModel.from_fov(160, 120, 130.0)
    render_view(
        robot_with_board, 0.0, small, seed=9, noise_sigma=4.0
    )  # pool sized for a small image
    again, _ = render_view(robot_with_board, 0.0, pinhole, seed=9, noise_sigma=4.0)
    assert np.array_equal(first, again)


def test_board_pose_centres_the_board_and_rejects_oversized_boards() -> None:
    robot = RobotModel.procedural("F", 6)
    index, clear_h = robot.sides["front"]
    face = robot.faces[index]
    marker = Marker.chessboard(5, 4, 0.01)
    pose = robot.board_pose(marker, "front")
    # The board's middle inner corner region lies at the middle of the face, on its plane.
    centre_marker = np.array([2 * 0.01, 1.5 * 0.01, 0.0, 1.0])
    centre = (pose @ centre_marker)[:3]
    width_m = face.polygon_st_m[:, 0].max()
    expected = face.origin_m + width_m / 2 * face.u + clear_h / 2 * face.v
    np.testing.assert_allclose(centre, expected, atol=1e-9)
    np.testing.assert_allclose(pose[:3, 2], -face.normal, atol=1e-12)  # z into the robot
    with_board = robot.with_marker(marker, pose)
    assert with_board.faces[with_board.marker_faces[0]].parent == index
    with pytest.raises(ValueError, match="does not fit"):
        robot.board_pose(Marker.chessboard(7, 6, 0.05), "front")
    with pytest.raises(ValueError, match="no side"):
        robot.board_pose(marker, "top")


def test_free_standing_board_and_truth_poses(pinhole: CameraModel) -> None:
    """A board on a post in front of the robot (no parent face) is drawn and its truth holds."""
    robot = RobotModel.procedural("G", 2)
    marker = Marker.chessboard(5, 4, 0.03)
    # Upright board 0.2 m in front of the robot's right side, facing -y (towards angle 0).
    rot = np.column_stack([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    robot_T_marker = pose_matrix(rot, np.array([-0.06, -robot.size_m[1] / 2 - 0.2, 0.25]))
    robot = robot.with_marker(marker, robot_T_marker)
    assert robot.faces[robot.marker_faces[0]].parent is None
    world_T_robot = pose_matrix(
        cv2.Rodrigues(np.array([0.0, 0.0, 0.4]))[0], np.array([0.3, -0.2, 0.0])
    )
    world_T_camera = world_T_robot @ camera_pose_for_view(0.0, 1.0)
    image, truth = render(Scene([(robot, world_T_robot)]), pinhole, world_T_camera)
    np.testing.assert_allclose(
        truth.T_camera_robot[0], np.linalg.inv(world_T_camera) @ world_T_robot, atol=1e-12
    )
    np.testing.assert_allclose(
        truth.markers[0].T_camera_marker, truth.T_camera_robot[0] @ robot_T_marker, atol=1e-12
    )
    found = detect_chessboard(image, (5, 4))
    assert found is not None
    assert np.linalg.norm(found - truth.markers[0].corners_px, axis=1).max() < 0.3


def test_labels_grow_as_the_camera_approaches(pinhole: CameraModel) -> None:
    robot = RobotModel.procedural("H", 4)
    near = (render_view(robot, 45.0, pinhole, distance_m=0.8)[1].labels == 0).sum()
    far = (render_view(robot, 45.0, pinhole, distance_m=1.6)[1].labels == 0).sum()
    # Apparent area falls with the square of the distance (roughly: perspective, not exact).
    assert 2.5 < near / far < 6.0


def test_apriltag_truth_matches_detection(camera: CameraModel) -> None:
    robot = RobotModel.procedural("T", 14)
    marker = Marker.apriltag(3, 0.07)
    robot = robot.with_marker(marker, robot.board_pose(marker, "right"))
    image, truth = render_view(robot, -20.0, camera, distance_m=0.6)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    corners, ids, _ = cv2.aruco.ArucoDetector(dictionary, params).detectMarkers(
        cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    )
    assert ids is not None and ids.ravel().tolist() == [3]
    assert truth.markers[0].visible
    found, expected = corners[0].reshape(4, 2), truth.markers[0].corners_px
    # Sub-pixel refinement of an L-shaped (not X-shaped) corner is pulled ~0.1-0.3 px inwards;
    # the pulls cancel in the tag's centre, which must sit where the truth puts it.
    assert np.linalg.norm(found - expected, axis=1).max() < 0.5
    assert np.linalg.norm(found.mean(axis=0) - expected.mean(axis=0)) < 0.15
    with pytest.raises(ValueError, match="not in"):
        Marker.apriltag(10_000, 0.05)


def test_uniform_backdrop_without_floor(pinhole: CameraModel) -> None:
    robot = RobotModel.procedural("K", 5)
    scene = Scene([(robot, np.eye(4))], floor=False, backdrop_bgr=(0, 0, 0))
    image, truth = render(scene, pinhole, camera_pose_for_view(30.0, 1.2))
    outside = truth.labels == -1
    assert outside.any() and (~outside).sum() > 2000
    assert image[outside].max() == 0
    assert image[~outside].mean() > 40


def test_robot_without_faces_and_a_bare_plate(pinhole: CameraModel) -> None:
    """A model may be just a marker plate (calibration targets), or empty (nothing drawn)."""
    empty = RobotModel("empty", (), (0.1, 0.1, 0.1))
    marker = Marker.chessboard(5, 4, 0.03)
    plate = empty.with_marker(marker, np.eye(4))
    pose = pose_matrix(np.eye(3), np.array([-0.06, -0.045, -0.5]))  # camera 0.5 m in front
    image, truth = render(
        Scene([(empty, np.eye(4)), (plate, np.eye(4))], floor=False), pinhole, pose
    )
    assert (truth.labels == 0).sum() == 0 and (truth.labels == 1).sum() > 10_000
    assert truth.markers[0].robot_index == 1 and truth.markers[0].visible
    found = detect_chessboard(image, (5, 4))
    assert found is not None
    assert np.linalg.norm(found - truth.markers[0].corners_px, axis=1).max() < 0.3


def test_depth_test_keeps_a_board_standing_at_the_far_end_of_a_plate(pinhole: CameraModel) -> None:
    """Visibility is per pixel: a far, small face above a near, big one is not painted over.

    Ordering faces by centroid (painter's algorithm) draws the big plate last here, because its
    centroid is nearer, and hides the foot of the standing board.
    """
    empty = RobotModel("empty", (), (0.1, 0.1, 0.1))
    plate = Marker.chessboard(7, 6, 0.05)  # lying face up, about 0.5 x 0.45 m
    face_up = np.column_stack([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    floor_plate = empty.with_marker(plate, pose_matrix(face_up, np.array([-0.15, 0.125, 0.0])))
    board = Marker.chessboard(5, 4, 0.03)  # upright near the plate's far end, facing -x
    facing_minus_x = np.column_stack([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    foot_m = float(board.face.polygon_st_m[:, 1].max())  # from the origin down to the lower edge
    standing = empty.with_marker(
        board, pose_matrix(facing_minus_x, np.array([0.12, 0.06, foot_m + 0.002]))
    )
    camera_at = np.array([-0.9, 0.0, 0.9])
    forward = np.array([0.25, 0.0, 0.05]) - camera_at
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    pose = pose_matrix(np.column_stack([right, np.cross(forward, right), forward]), camera_at)
    scene = Scene([(floor_plate, np.eye(4)), (standing, np.eye(4))], floor=False)
    _, truth = render(scene, pinhole, pose)
    plate_truth, board_truth = truth.markers
    assert plate_truth.robot_index == 0 and board_truth.robot_index == 1
    # The board's image overlaps the plate's, and the board is in front: all its corners show.
    assert board_truth.visible
    px = np.rint(board_truth.corners_px).astype(int)
    assert (truth.labels[px[:, 1], px[:, 0]] == 1).all()
    # Plate corners behind the board are hidden, the others visible.
    assert 0 < plate_truth.corners_visible.sum() < len(plate_truth.corners_visible)
