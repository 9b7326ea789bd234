"""Board detection: corner accuracy on drawn boards, quick None without a board, size mistakes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tropha_cli.vision import boards
from tropha_cli.vision.boards import (
    CharucoSpec,
    ChessboardSpec,
    detect_board,
    find_size_mistake,
    size_mistake_candidates,
)

SQUARE_PX = 40
MARGIN_PX = 40


SUPERSAMPLE = 4
# Index coordinates of a SUPERSAMPLE-times finer grid -> coordinates of the coarse grid
# (pixel k is centred on k in both): fine pixel m is centred at (m + 0.5) / S - 0.5.
_FINE_TO_COARSE = np.array(
    [
        [1 / SUPERSAMPLE, 0, 0.5 / SUPERSAMPLE - 0.5],
        [0, 1 / SUPERSAMPLE, 0.5 / SUPERSAMPLE - 0.5],
        [0, 0, 1],
    ]
)


def chessboard_image(cols: int, rows: int, homography: np.ndarray, size=(640, 480), blur_px=0.8):
    """A board of (cols+1) x (rows+1) squares warped into the image; returns image and true corners.

    Drawn 4x finer and averaged down, so that edges are anti-aliased as in a camera image.
    """
    s = SUPERSAMPLE
    width = (cols + 1) * SQUARE_PX + 2 * MARGIN_PX
    height = (rows + 1) * SQUARE_PX + 2 * MARGIN_PX
    flat = np.full((height * s, width * s), 255, np.uint8)
    for i in range(rows + 1):
        for j in range(cols + 1):
            if (i + j) % 2 == 0:
                y0, x0 = (MARGIN_PX + i * SQUARE_PX) * s, (MARGIN_PX + j * SQUARE_PX) * s
                flat[y0 : y0 + SQUARE_PX * s, x0 : x0 + SQUARE_PX * s] = 0
    fine_h = np.linalg.inv(_FINE_TO_COARSE) @ homography @ _FINE_TO_COARSE
    fine = cv2.warpPerspective(
        flat, fine_h, (size[0] * s, size[1] * s), flags=cv2.INTER_LINEAR, borderValue=255
    )
    image = cv2.resize(fine, size, interpolation=cv2.INTER_AREA)
    if blur_px:
        image = cv2.GaussianBlur(image, (0, 0), blur_px)
    ys, xs = np.mgrid[0:rows, 0:cols]
    # Pixel k covers [k - 0.5, k + 0.5]: a square edge at index a lies at a - 0.5.
    flat_corners = np.stack(
        [MARGIN_PX + (xs + 1) * SQUARE_PX - 0.5, MARGIN_PX + (ys + 1) * SQUARE_PX - 0.5], -1
    )
    corners = cv2.perspectiveTransform(
        flat_corners.reshape(-1, 1, 2).astype(np.float64), homography
    )
    return image, corners.reshape(-1, 2)


def tilted_homography(scale=0.9, tilt=0.0004, shift=(60.0, 40.0)) -> np.ndarray:
    return np.array([[scale, 0.08, shift[0]], [-0.05, scale, shift[1]], [tilt, 0.0002, 1.0]])


def same_up_to_order(found: np.ndarray, truth: np.ndarray) -> float:
    """Largest corner error, allowing the 180-degree order ambiguity of a symmetric board."""
    return min(np.abs(found - truth).max(), np.abs(found[::-1] - truth).max())


def test_object_points_are_row_major_inner_corners():
    spec = ChessboardSpec(4, 3, 0.025)
    pts = spec.object_points_m
    assert pts.shape == (12, 3)
    np.testing.assert_allclose(pts[1], [0.025, 0, 0])
    np.testing.assert_allclose(pts[4], [0, 0.025, 0])
    np.testing.assert_allclose(pts[-1], [0.075, 0.05, 0])


@pytest.mark.parametrize("blur_px", [0.6, 1.5])
def test_chessboard_corners_are_subpixel_accurate(blur_px):
    image, truth = chessboard_image(9, 6, tilted_homography(), blur_px=blur_px)
    detection = detect_board(image, ChessboardSpec(9, 6, 0.02), timeout_ms=1000)
    assert detection is not None
    assert detection.corners_px.shape == (54, 2)
    np.testing.assert_array_equal(detection.ids, np.arange(54))
    assert same_up_to_order(detection.corners_px, truth) < 0.1


def test_detection_order_matches_object_points():
    image, truth = chessboard_image(8, 5, tilted_homography(tilt=0.0))
    detection = detect_board(image, ChessboardSpec(8, 5, 0.03), timeout_ms=1000)
    assert detection is not None
    # A homography from the board plane must map object points onto the detected corners.
    h, _ = cv2.findHomography(detection.object_points_m[:, :2], detection.corners_px)
    mapped = cv2.perspectiveTransform(detection.object_points_m[:, None, :2], h).reshape(-1, 2)
    assert np.abs(mapped - detection.corners_px).max() < 0.1


def test_small_image_is_searched_at_full_resolution():
    h = np.diag([0.45, 0.45, 1.0])
    image, truth = chessboard_image(6, 4, h, size=(200, 150), blur_px=0.5)
    detection = detect_board(image, ChessboardSpec(6, 4, 0.02))
    assert detection is not None
    assert same_up_to_order(detection.corners_px, truth) < 0.15


@pytest.mark.parametrize("kind", ["blank", "noise", "blobs", "stripes"])
def test_no_board_gives_none(kind):
    rng = np.random.default_rng(3)
    if kind == "blank":
        image = np.full((480, 640), 128, np.uint8)
    elif kind == "noise":
        image = rng.integers(0, 256, (480, 640), dtype=np.uint8)
    elif kind == "blobs":
        blobs = cv2.GaussianBlur(rng.integers(0, 256, (480, 640), dtype=np.uint8), (0, 0), 3)
        image = cv2.normalize(blobs, None, 0, 255, cv2.NORM_MINMAX)
    else:
        image = np.tile(((np.arange(640) // 20) % 2 * 255).astype(np.uint8), (480, 1))
    assert detect_board(image, ChessboardSpec(9, 6, 0.025)) is None


def test_slow_stages_are_skipped_once_the_budget_is_spent(monkeypatch):
    # Make the fast quad detector miss, and count the calls of the slower sector-based one.
    image, truth = chessboard_image(9, 6, tilted_homography())
    spec = ChessboardSpec(9, 6, 0.02)
    calls = []
    real_sb = cv2.findChessboardCornersSB

    def counting_sb(*args, **kwargs):
        calls.append(args[0].shape)
        return real_sb(*args, **kwargs)

    monkeypatch.setattr(boards.cv2, "findChessboardCorners", lambda *a, **k: (False, None))
    monkeypatch.setattr(boards.cv2, "findChessboardCornersSB", counting_sb)
    found = detect_board(image, spec, timeout_ms=10_000)
    assert found is not None and same_up_to_order(found.corners_px, truth) < 0.1
    assert calls == [(240, 320)]  # the half-resolution search found it, no full-resolution one

    calls.clear()
    seconds = iter(range(1000))  # every clock reading is one second later than the last
    search = boards.search_board(image, spec, timeout_ms=100, clock=lambda: float(next(seconds)))
    assert search.detection is None and search.timed_out  # cut short, not "no board"
    assert calls == []


def test_a_search_that_ran_to_its_end_is_not_timed_out():
    image, _ = chessboard_image(9, 6, tilted_homography())
    found = boards.search_board(image, ChessboardSpec(9, 6, 0.02), timeout_ms=80)
    assert found.detection is not None and not found.timed_out
    # The quick check rejects a frame without a board at once: a verdict, whatever the budget.
    blank = np.full((480, 640), 128, np.uint8)
    assert boards.search_board(blank, ChessboardSpec(9, 6, 0.02), timeout_ms=1) == (
        boards.BoardSearch(None, timed_out=False)
    )


def test_size_mistakes_are_recognised():
    image, _ = chessboard_image(9, 6, tilted_homography())
    given_squares = ChessboardSpec(10, 7, 0.02)  # squares counted instead of inner corners
    assert detect_board(image, given_squares) is None
    mistake = find_size_mistake(image, given_squares)
    assert mistake is not None and {mistake.cols, mistake.rows} == {9, 6}
    candidates = size_mistake_candidates(ChessboardSpec(9, 6, 0.02))
    assert ChessboardSpec(6, 9, 0.02) in candidates and ChessboardSpec(8, 5, 0.02) in candidates


def test_size_candidates_include_the_true_size_largest_first():
    # Issue 9: for --cols 9 --rows 7 the old candidates (swapped, both -1, both +1) left out 9x6.
    candidates = [c.pattern_size for c in size_mistake_candidates(ChessboardSpec(9, 7, 0.02))]
    assert (9, 6) in candidates and (9, 7) not in candidates
    areas = [cols * rows for cols, rows in candidates]
    assert areas == sorted(areas, reverse=True)
    assert candidates.index((10, 8)) < candidates.index((8, 10))  # the user's orientation first


@pytest.mark.parametrize("given", [(9, 7), (10, 7), (8, 5), (10, 6), (7, 6)])
def test_the_whole_board_is_suggested_not_a_part(given):
    image, _ = chessboard_image(9, 6, tilted_homography())
    mistake = find_size_mistake(image, ChessboardSpec(*given, 0.02), timeout_ms=2000)
    assert mistake is not None and mistake.pattern_size == (9, 6)


@pytest.mark.parametrize(
    "cols, rows, first_col, first_row", [(7, 6, 0, 0), (8, 6, 1, 0), (9, 5, 0, 1), (7, 4, 1, 1)]
)
def test_a_part_of_a_board_is_told_from_the_whole(cols, rows, first_col, first_row):
    image, truth = chessboard_image(9, 6, tilted_homography())
    grid = truth.reshape(6, 9, 2)
    part = grid[first_row : first_row + rows, first_col : first_col + cols].reshape(-1, 2)
    assert boards.continues_beyond(image, part, (cols, rows))
    assert not boards.continues_beyond(image, truth, (9, 6))


def test_charuco_corners_match_board_geometry():
    spec = CharucoSpec(7, 5, 0.04, 0.03, "DICT_4X4_50")
    s = SUPERSAMPLE
    flat = spec.board.generateImage((700 * s, 500 * s), marginSize=40 * s)
    h = np.array([[0.8, 0.05, 50.0], [-0.03, 0.8, 40.0], [0.0002, 0.0001, 1.0]])
    fine_h = np.linalg.inv(_FINE_TO_COARSE) @ h @ _FINE_TO_COARSE
    fine = cv2.warpPerspective(flat, fine_h, (640 * s, 480 * s), borderValue=255)
    image = cv2.GaussianBlur(
        cv2.resize(fine, (640, 480), interpolation=cv2.INTER_AREA), (0, 0), 0.7
    )
    detection = detect_board(image, spec)
    assert detection is not None
    assert len(detection) == 24  # (7-1) x (5-1) inner corners
    np.testing.assert_allclose(detection.object_points_m, spec.object_points_m[detection.ids])
    hom, _ = cv2.findHomography(detection.object_points_m[:, :2], detection.corners_px)
    mapped = cv2.perspectiveTransform(detection.object_points_m[:, None, :2], hom).reshape(-1, 2)
    assert np.abs(mapped - detection.corners_px).max() < 0.3


def test_charuco_spec_rejects_bad_values():
    with pytest.raises(ValueError, match="dictionary"):
        CharucoSpec(5, 5, 0.04, 0.03, "DICT_NOPE")
    with pytest.raises(ValueError, match="smaller"):
        CharucoSpec(5, 5, 0.04, 0.05)
    with pytest.raises(ValueError, match="fewer"):
        CharucoSpec(20, 20, 0.04, 0.03, "DICT_4X4_50")


@pytest.mark.realdata
def test_opencv_samples_detected_like_opencv(real_data):
    paths = sorted((real_data / "calib" / "opencv_samples").glob("*[0-9][0-9].jpg"))
    assert len(paths) == 26  # left and right 01..14 without 10
    for path in paths:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        detection = detect_board(gray, ChessboardSpec(9, 6, 0.025), timeout_ms=2000)
        assert detection is not None, path.name
        # OpenCV's own procedure (its calibration test): classic detector at full resolution +
        # cornerSubPix (5, 5), here run to convergence.
        _, ref = cv2.findChessboardCorners(gray, (9, 6))
        ref = cv2.cornerSubPix(gray, ref, (5, 5), (-1, -1), (3, 50, 0.001)).reshape(-1, 2)
        assert same_up_to_order(detection.corners_px, ref) < 0.05, path.name


@pytest.mark.realdata
def test_part_of_a_larger_board_is_not_taken_for_the_board(real_data):
    # On this 13x12 board, findChessboardCornersSB without CALIB_CB_LARGER reports a 9x6 part
    # of it as a 9x6 board (checked below), which would give wrong correspondences.
    gray = cv2.imread(str(real_data / "calib" / "bouguet" / "Image12.tif"), cv2.IMREAD_GRAYSCALE)
    half = cv2.resize(gray, (320, 240), interpolation=cv2.INTER_AREA)
    assert cv2.findChessboardCornersSB(half, (9, 6), flags=cv2.CALIB_CB_NORMALIZE_IMAGE)[0]
    assert detect_board(gray, ChessboardSpec(13, 12, 0.03), timeout_ms=10_000) is not None
    assert detect_board(gray, ChessboardSpec(9, 6, 0.03), timeout_ms=10_000) is None


@pytest.mark.realdata
def test_a_part_of_opencvs_board_is_refused(real_data):
    # Not every part is refused on these photos (blurred outer squares, see CONTINUES_...):
    # left02.jpg shows the squares beyond the parts clearly.
    gray = cv2.imread(str(real_data / "calib" / "opencv_samples" / "left02.jpg"), 0)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    for part in ((7, 6), (8, 6)):
        assert cv2.findChessboardCorners(gray, part, flags=flags)[0]  # a part of the 9x6
        assert detect_board(gray, ChessboardSpec(*part, 0.025), timeout_ms=2000) is None
    assert detect_board(gray, ChessboardSpec(9, 6, 0.025), timeout_ms=2000) is not None


@pytest.mark.realdata
def test_parts_of_bouguets_board_are_refused_and_whole_boards_kept(real_data):
    # The classic detector finds a 12x12 part of the 13x12 board in most of these images.
    paths = sorted((real_data / "calib" / "bouguet").glob("Image*.tif"))
    parts = 0
    for path in paths:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        found, corners = cv2.findChessboardCorners(
            gray, (12, 12), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        )
        if found:
            parts += 1
            assert boards.continues_beyond(gray, corners.reshape(-1, 2).astype(float), (12, 12))
            assert detect_board(gray, ChessboardSpec(12, 12, 0.03), timeout_ms=2000) is None
        whole = detect_board(gray, ChessboardSpec(13, 12, 0.03), timeout_ms=2000)
        if whole is not None:
            assert not boards.continues_beyond(gray, whole.corners_px, (13, 12)), path.name
    assert parts >= 10


@pytest.mark.realdata
@pytest.mark.parametrize(
    "image, given, whole",
    [
        ("opencv_samples/left01.jpg", (9, 7), (9, 6)),  # the case: 8x6 was suggested
        ("opencv_samples/left02.jpg", (10, 7), (9, 6)),
        ("opencv_samples/left05.jpg", (8, 5), (9, 6)),
        ("bouguet/Image1.tif", (12, 11), (13, 12)),  # only the sector-based detector sees it
        ("bouguet/Image2.tif", (14, 13), (13, 12)),
    ],
)
def test_real_boards_are_suggested_whole(real_data, image, given, whole):
    gray = cv2.imread(str(real_data / "calib" / image), cv2.IMREAD_GRAYSCALE)
    mistake = find_size_mistake(gray, ChessboardSpec(*given, 0.025), timeout_ms=2000)
    assert mistake is not None and mistake.pattern_size == whole
