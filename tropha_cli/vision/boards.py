"""Calibration boards (chessboard, ChArUco) and their time-bounded, sub-pixel detection.

Pure computation: a grey image array goes in, corner pixels and the matching board points come out.
``cv2.findChessboardCorners`` can search for seconds or minutes on a frame without a board
(opencv#23558), so chessboard detection runs in stages, cheapest first, and a frame that fails the
quick ``checkChessboard`` test is given up at once; the slower stages only run while time is left.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from tropha_cli.vision.budgets import FRAME_TIMEOUT_MS

# cornerSubPix stop rule: 40 iterations or a move below 0.001 px. OpenCV's own calibration test
# uses (30, 0.1); a tighter eps makes the result independent of where the coarse stage started.
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 40, 0.001)
# Half window of cornerSubPix: (5, 5) as in OpenCV's calibration sample, smaller for small squares
# so that the window never reaches the neighbouring corners.
SUBPIX_HALF_WINDOW_MAX_PX = 5
SUBPIX_HALF_WINDOW_MIN_PX = 2
# Images with a short side at least this long are searched at half resolution, then refined at
# full resolution: 4x fewer pixels for the coarse search, same final accuracy.
HALF_RES_MIN_SIDE_PX = 400
# The pre-check image is at most this wide or high (checkChessboard's cost grows with area).
PRECHECK_MAX_SIDE_PX = 640
# Worst time of findChessboardCornersSB on frames without a board, per megapixel: 90 ms on
# 320x240 blob-noise frames (benchmarks/bench_calibrate.py, one core of the development machine).
SB_COST_MS_PER_MPIX = 1200.0
# ChArUco boards give a detection only with at least this many interpolated corners (PnP needs 4).
MIN_CHARUCO_CORNERS = 4
# A found grid is part of a larger board when the squares one beyond its outer squares repeat the
# board's dark / light alternation with at least this share of the board's own contrast (a real
# board edge has a plain margin there). Measured on OpenCV's left/right*.jpg and Bouguet's images:
# whole boards reach at most 0.44 (narrow paper margins on a busy background); parts of larger
# boards 0.8-1.1 on Bouguet's, 0.0-1.0 on OpenCV's (blurred, foreshortened outer squares): the
# guard refuses the clear cases, not all.
CONTINUES_CONTRAST_SHARE = 0.55
# A side is judged only when at least this many (and two thirds) of its next squares are in view.
MIN_RING_SQUARES = 4
# Below this contrast (grey levels) between the board's dark and light squares, do not judge.
MIN_BOARD_CONTRAST = 20.0
# The size search for error messages grows a grid seen by at most this many rows and columns.
MAX_SIZE_GROWTH = 20


@dataclass(frozen=True)
class ChessboardSpec:
    """A chessboard by its INNER corners (a board of 10 x 7 squares has 9 x 6 inner corners)."""

    cols: int
    rows: int
    square_m: float

    def __post_init__(self) -> None:
        if self.cols < 2 or self.rows < 2:
            raise ValueError(
                f"a chessboard needs at least 2 x 2 inner corners, got {self.cols} x {self.rows}"
            )
        if not self.square_m > 0:
            raise ValueError(f"square size must be positive, got {self.square_m * 1000:g} mm")

    @property
    def pattern_size(self) -> tuple[int, int]:
        """(cols, rows) as OpenCV's patternSize."""
        return (self.cols, self.rows)

    @property
    def object_points_m(self) -> np.ndarray:
        """Inner corners on the board plane: (cols*rows, 3) float64, metres, z = 0, row-major."""
        ys, xs = np.mgrid[0 : self.rows, 0 : self.cols]
        pts = np.zeros((self.rows * self.cols, 3), dtype=np.float64)
        pts[:, 0] = xs.reshape(-1) * self.square_m
        pts[:, 1] = ys.reshape(-1) * self.square_m
        return pts

    def describe(self) -> str:
        """Human-readable spec, e.g. ``chessboard 9x6 inner corners, 25 mm``."""
        return (
            f"chessboard {self.cols}x{self.rows} inner corners, {self.square_m * 1e3:g} mm squares"
        )


@dataclass(frozen=True)
class CharucoSpec:
    """A ChArUco board by its number of SQUARES, square and marker side in metres and dictionary."""

    squares_x: int
    squares_y: int
    square_m: float
    marker_m: float
    dictionary: str = "DICT_4X4_50"
    # OpenCV < 4.6 boards with an even number of rows put a marker in the top-left square.
    legacy_pattern: bool = False
    _board: cv2.aruco.CharucoBoard = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.squares_x < 2 or self.squares_y < 2:
            raise ValueError(
                f"a ChArUco board needs at least 2 x 2 squares, got {self.squares_x} x {self.squares_y}"
            )
        if not 0 < self.marker_m < self.square_m:
            raise ValueError(
                f"marker side {self.marker_m * 1000:g} mm must be positive and smaller than the square {self.square_m * 1000:g} mm"
            )
        if not self.dictionary.startswith("DICT_") or not hasattr(cv2.aruco, self.dictionary):
            raise ValueError(f"unknown ArUco dictionary {self.dictionary!r}")
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        needed = (self.squares_x * self.squares_y) // 2
        if dictionary.bytesList.shape[0] < needed:
            raise ValueError(
                f"{self.dictionary} has fewer than the {needed} markers this board needs"
            )
        board = cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square_m, self.marker_m, dictionary
        )
        board.setLegacyPattern(self.legacy_pattern)
        object.__setattr__(self, "_board", board)

    @property
    def board(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV board object."""
        return self._board

    @property
    def object_points_m(self) -> np.ndarray:
        """Inner chessboard corners, indexed by ChArUco id: ((sx-1)*(sy-1), 3) float64, metres."""
        return np.asarray(self._board.getChessboardCorners(), dtype=np.float64).reshape(-1, 3)

    def describe(self) -> str:
        """Human-readable spec."""
        return (
            f"ChArUco {self.squares_x}x{self.squares_y} squares, {self.square_m * 1e3:g} mm squares, "
            f"{self.marker_m * 1e3:g} mm markers, {self.dictionary}"
        )


BoardSpec = ChessboardSpec | CharucoSpec


@dataclass(frozen=True)
class BoardDetection:
    """Corners found in one image.

    corners_px: (N, 2) float64, sub-pixel image coordinates. ids: (N,) int64 indices into the
    spec's ``object_points_m``. object_points_m: (N, 3) float64, the matching board points.
    """

    corners_px: np.ndarray
    ids: np.ndarray
    object_points_m: np.ndarray

    def __len__(self) -> int:
        return int(self.ids.shape[0])


@dataclass(frozen=True)
class BoardSearch:
    """The outcome of one bounded search: the detection, or None and whether time ran out.

    timed_out: no board was found AND a search stage that might have found it was skipped
    because its expected cost did not fit in the time left; "no board" is then not a verdict.
    """

    detection: BoardDetection | None
    timed_out: bool = False


def search_board(
    gray: np.ndarray,
    spec: BoardSpec,
    *,
    timeout_ms: float = FRAME_TIMEOUT_MS,
    clock: Callable[[], float] = time.perf_counter,
) -> BoardSearch:
    """Find the board in a grey image within a time budget, and say whether the budget cut it short.

    gray: (H, W) uint8. ``timeout_ms`` bounds the optional slower stages: each starts only if
    its expected worst cost fits in the time left. The quick check and the first (classic)
    search always run: together about 10-70 ms at 640x480 on frames without a board.
    ``clock`` (seconds) is the only time source; the budget is the one reason it is read.
    """
    gray = _check_gray(gray)
    if isinstance(spec, ChessboardSpec):
        return _detect_chessboard(gray, spec, timeout_ms, clock)
    if isinstance(spec, CharucoSpec):
        return BoardSearch(_detect_charuco(gray, spec))
    raise TypeError(f"unknown board spec {type(spec).__name__}")


def detect_board(
    gray: np.ndarray,
    spec: BoardSpec,
    *,
    timeout_ms: float = FRAME_TIMEOUT_MS,
    clock: Callable[[], float] = time.perf_counter,
) -> BoardDetection | None:
    """Find the board in a grey image, or None; a frame without a board returns quickly.

    :func:`search_board` without the timed-out flag (see there for the budget).
    """
    return search_board(gray, spec, timeout_ms=timeout_ms, clock=clock).detection


def size_mistake_candidates(spec: ChessboardSpec) -> list[ChessboardSpec]:
    """Board sizes a user may mean instead, largest first: each count off by up to one, either way round.

    That covers squares counted instead of inner corners (10x7 for 9x6), one count off (9x7 for
    9x6) and the two counts swapped. Equal areas keep the user's orientation first.
    """
    sizes: list[tuple[int, int]] = []
    for cols, rows in (spec.pattern_size, (spec.rows, spec.cols)):
        for dc in (-1, 0, 1):
            for dr in (-1, 0, 1):
                size = (cols + dc, rows + dr)
                if min(size) >= 2 and size != spec.pattern_size and size not in sizes:
                    sizes.append(size)
    # sorted() is stable: at equal area the user's orientation, listed first, stays first.
    sizes = sorted(sizes, key=lambda size: -size[0] * size[1])
    return [ChessboardSpec(cols, rows, spec.square_m) for cols, rows in sizes]


def find_size_mistake(
    gray: np.ndarray, spec: ChessboardSpec, *, timeout_ms: float = FRAME_TIMEOUT_MS
) -> ChessboardSpec | None:
    """The size of the whole board in this image when it is not ``spec``'s (for error messages).

    The quick grid detector finds any part of a board as readily as the whole, so the largest
    candidate it sees is grown one row or column at a time while a larger grid is seen, and
    the sector-based detector, allowed to report a larger board than asked (CALIB_CB_LARGER),
    may jump to the whole board. The answer is the largest size that :func:`detect_board`
    (with its part-of-a-board check) then finds in full; never a part it recognises as one.
    """
    gray = _check_gray(gray)
    candidates = size_mistake_candidates(spec)
    seen = [c.pattern_size for c in candidates if _grid_seen(gray, c.pattern_size)]
    sizes: list[tuple[int, int]] = []
    if seen:
        cols, rows = seen[0]
        for _ in range(MAX_SIZE_GROWTH):
            steps = ((cols + 1, rows), (cols, rows + 1))
            larger = next((size for size in steps if _grid_seen(gray, size)), None)
            if larger is None:
                break
            cols, rows = larger
        sizes += [(cols, rows), seen[0]]
    # The sector-based detector also finds the strongly distorted boards the quick one misses
    # (Bouguet's images); seeded with the smallest candidate it is the most likely to start.
    for seed in dict.fromkeys([*sizes[:1], candidates[-1].pattern_size]):
        board = _sector_board_size(gray, seed)
        if board is not None:
            sizes.append(board)
    oriented = [_orient_like(size, spec.pattern_size) for size in sizes]
    for size in sorted(dict.fromkeys(oriented), key=lambda size: -size[0] * size[1]):
        if size == spec.pattern_size:
            continue
        candidate = ChessboardSpec(*size, spec.square_m)
        if detect_board(gray, candidate, timeout_ms=timeout_ms) is not None:
            return candidate
    return None


def larger_grid_seen(gray: np.ndarray, spec: ChessboardSpec) -> ChessboardSpec | None:
    """A grid one column or one row larger than ``spec``'s, if the quick detector sees one.

    For a warning beside a pose found with ``spec``: the part-of-a-board guard
    (:func:`continues_beyond`) refuses the clear cases only, and a pose from a part of a larger
    board is off by whole squares (an 8 x 6 grid is found on OpenCV's 9 x 6 left01.jpg).
    """
    gray = _check_gray(gray)
    for size in ((spec.cols + 1, spec.rows), (spec.cols, spec.rows + 1)):
        if _grid_seen(gray, size):
            return ChessboardSpec(*size, spec.square_m)
    return None


def _orient_like(size: tuple[int, int], like: tuple[int, int]) -> tuple[int, int]:
    """``size`` turned so that its longer count is where ``like`` has its longer one."""
    if (size[0] > size[1] and like[0] < like[1]) or (size[0] < size[1] and like[0] > like[1]):
        return (size[1], size[0])
    return size


def _grid_seen(gray: np.ndarray, size: tuple[int, int]) -> bool:
    """Whether the quick grid detector sees a grid of this many inner corners (a part counts)."""
    height, width = gray.shape
    pre_scale = min(1.0, PRECHECK_MAX_SIDE_PX / max(height, width))
    pre = gray if pre_scale == 1.0 else _resize(gray, pre_scale)
    if not cv2.checkChessboard(pre, size):
        return False
    scale = 0.5 if min(height, width) >= HALF_RES_MIN_SIDE_PX else 1.0
    work = gray if scale == 1.0 else _resize(gray, scale)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    return bool(cv2.findChessboardCorners(work, size, flags=flags)[0])


def _sector_board_size(gray: np.ndarray, size: tuple[int, int]) -> tuple[int, int] | None:
    """The size of the board the sector-based detector finds, ``size`` or larger, or None.

    Its meta output has one entry per inner corner of the board found, (rows, cols) in the
    order it walked the board, which may be either way round.
    """
    found, _corners, meta = cv2.findChessboardCornersSBWithMeta(
        gray, size, cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_LARGER
    )
    if not found or meta is None:
        return None
    rows, cols = meta.shape[:2]
    return _orient_like((int(cols), int(rows)), size)


def _check_gray(gray: np.ndarray) -> np.ndarray:
    gray = np.asarray(gray)
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise ValueError(f"expected a (H, W) uint8 grey image, got shape {gray.shape} {gray.dtype}")
    return np.ascontiguousarray(gray)


def _detect_chessboard(
    gray: np.ndarray, spec: ChessboardSpec, timeout_ms: float, clock: Callable[[], float]
) -> BoardSearch:
    start = clock()
    size = spec.pattern_size
    height, width = gray.shape
    # Stage 1: reject frames without a chessboard-like grid of quads (a few ms, see module doc).
    pre_scale = min(1.0, PRECHECK_MAX_SIDE_PX / max(height, width))
    pre = gray if pre_scale == 1.0 else _resize(gray, pre_scale)
    if not cv2.checkChessboard(pre, size):
        return BoardSearch(None)

    # Coarse search at half resolution when the image is large enough.
    scale = 0.5 if min(height, width) >= HALF_RES_MIN_SIDE_PX else 1.0
    work = gray if scale == 1.0 else _resize(gray, scale)
    # Stage 2: the classic quad detector, fast on clear boards. Its corners can be 5 px off
    # (OpenCV's left03.jpg at half resolution): refine them on the search image first, where
    # the standard window still reaches them.
    found, corners = cv2.findChessboardCorners(
        work, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if found:
        corners = refine_corners(work, corners.reshape(-1, 2).astype(np.float64), size)
    # Stage 3 (and 4 at full resolution): the sector-based detector, robust to distortion, with
    # accurate corners but slower; each starts only if its expected worst cost fits in the
    # time left, so that a frame without a board stays within the budget.
    searches = [(work, scale)] + ([(gray, 1.0)] if scale != 1.0 else [])
    skipped = False
    for image, image_scale in searches:
        if found:
            break
        cost_ms = SB_COST_MS_PER_MPIX * image.size / 1e6
        if (clock() - start) * 1e3 + cost_ms > timeout_ms:
            skipped = True
            break
        # Without CALIB_CB_LARGER this detector reports a 9x6 part of a larger board as a
        # 9x6 board (seen on Bouguet's 13x12 images); with it, a larger board is reported
        # whole, and a board of the wrong size is not taken for the one asked for.
        found, corners = cv2.findChessboardCornersSB(
            image, size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_LARGER
        )
        if found and corners is not None and len(corners) != spec.cols * spec.rows:
            return BoardSearch(None)
        scale = image_scale
    if not found or corners is None:
        return BoardSearch(None, timed_out=skipped)

    coarse = corners.reshape(-1, 2).astype(np.float64)
    if scale != 1.0:
        # Pixel centres: full-resolution pixels 2i and 2i+1 average into half-resolution pixel i.
        coarse = (coarse + 0.5) / scale - 0.5
    refined = refine_corners(gray, coarse, size)
    if continues_beyond(gray, refined, size):
        return BoardSearch(None)
    ids = np.arange(spec.cols * spec.rows, dtype=np.int64)
    return BoardSearch(BoardDetection(refined, ids, spec.object_points_m))


def continues_beyond(
    gray: np.ndarray, corners_px: np.ndarray, pattern_size: tuple[int, int]
) -> bool:
    """Whether the chessboard grid found is clearly part of a larger board.

    The classic detector reports a 7 x 6 part of a 9 x 6 board as a 7 x 6 board, whose pose is
    then off by whole squares. corners_px: (cols*rows, 2) float64 in row-major grid order. On
    each side, each corner line running towards it is extended by a quadratic fit (perspective
    and lens distortion bend it) to the middle of the next square beyond the board's outer
    square; where most of those squares lie in the image, their levels are compared with the
    board's own dark / light alternation. A real board edge has a plain margin there.
    """
    cols, rows = pattern_size
    grid = corners_px.reshape(rows, cols, 2)
    height, width = gray.shape
    window = np.arange(-1, 2)

    def levels(points: np.ndarray) -> np.ndarray:
        """(m,) mean of the 3 x 3 pixels at each of (m, 2) points; NaN outside the image."""
        xy = np.rint(points).astype(np.intp)
        x, y = xy[:, 0], xy[:, 1]
        inside = (x >= 1) & (x < width - 1) & (y >= 1) & (y < height - 1)
        out = np.full(len(points), np.nan)
        patches = gray[
            y[inside, None, None] + window[None, :, None], x[inside, None, None] + window
        ]
        out[inside] = patches.reshape(-1, window.size**2).mean(axis=1)
        return out

    def alternation(values: np.ndarray, parity: np.ndarray) -> float | None:
        known = ~np.isnan(values)
        even, odd = values[known & (parity == 0)], values[known & (parity == 1)]
        return float(even.mean() - odd.mean()) if even.size and odd.size else None

    # Square (r, c) spans corners c..c+1 along a row and r..r+1 across rows; parity (r + c) % 2.
    inner = (grid[:-1, :-1] + grid[1:, :-1] + grid[:-1, 1:] + grid[1:, 1:]) / 4
    inner_parity = np.add.outer(np.arange(rows - 1), np.arange(cols - 1)).ravel() % 2
    contrast = alternation(levels(inner.reshape(-1, 2)), inner_parity)
    if contrast is None or abs(contrast) < MIN_BOARD_CONTRAST:
        return False
    by_columns = grid.transpose(1, 0, 2)
    # (corner lines running towards the side, their index to extend to): the middle of the
    # square at index -2 before the first corner or at index n after the last of n.
    sides = [(grid, -1.5), (grid, cols + 0.5), (by_columns, -1.5), (by_columns, rows + 0.5)]
    for lines, at in sides:
        n = lines.shape[1]
        degree = min(2, n - 1)
        # One fit for all lines and both coordinates: the columns of (n, lines * 2).
        coeffs = np.polyfit(
            np.arange(n, dtype=np.float64), lines.transpose(1, 0, 2).reshape(n, -1), degree
        )
        ends = (np.vander([at], degree + 1) @ coeffs).reshape(-1, 2)
        values = levels((ends[:-1] + ends[1:]) / 2)  # square k lies between lines k and k+1
        if np.count_nonzero(~np.isnan(values)) < max(MIN_RING_SQUARES, 2 * len(values) // 3):
            continue  # the next squares are mostly out of the image: cannot tell
        parity = (np.arange(len(values)) + (0 if at < 0 else n)) % 2
        side = alternation(values, parity)
        if side is not None and side * np.sign(contrast) > CONTINUES_CONTRAST_SHARE * abs(contrast):
            return True
    return False


def refine_corners(
    gray: np.ndarray, corners_px: np.ndarray, pattern_size: tuple[int, int]
) -> np.ndarray:
    """Sub-pixel corner positions with a window that fits between neighbouring corners.

    corners_px: (cols*rows, 2) float64 in row-major grid order. Returns (N, 2) float64.
    """
    cols, rows = pattern_size
    grid = corners_px.reshape(rows, cols, 2)
    steps = [
        np.linalg.norm(np.diff(grid, axis=a), axis=2).ravel()
        for a, n in ((1, cols), (0, rows))
        if n > 1
    ]
    # The median, not the minimum: one badly placed coarse corner must not shrink every window.
    spacing = float(np.median(np.concatenate(steps)))
    # A (2h+1)-wide window must stay inside half the distance to the next corner; wider ones
    # pulled corners of OpenCV's left12.jpg onto other edges.
    half = int(np.clip((spacing - 1.0) / 2.5, SUBPIX_HALF_WINDOW_MIN_PX, SUBPIX_HALF_WINDOW_MAX_PX))
    pts = corners_px.astype(np.float32).reshape(-1, 1, 2).copy()
    cv2.cornerSubPix(gray, pts, (half, half), (-1, -1), SUBPIX_CRITERIA)
    return pts.reshape(-1, 2).astype(np.float64)


def _detect_charuco(gray: np.ndarray, spec: CharucoSpec) -> BoardDetection | None:
    # ArUco detection time grows with the number of contours, not combinatorially, so it needs no
    # staging; the ChArUco detector interpolates and sub-pixel refines the chessboard corners.
    detector = cv2.aruco.CharucoDetector(spec.board)
    corners, ids, _marker_corners, _marker_ids = detector.detectBoard(gray)
    if corners is None or ids is None or len(ids) < MIN_CHARUCO_CORNERS:
        return None
    ids_flat = ids.reshape(-1).astype(np.int64)
    return BoardDetection(
        corners.reshape(-1, 2).astype(np.float64), ids_flat, spec.object_points_m[ids_flat]
    )


def _resize(gray: np.ndarray, scale: float) -> np.ndarray:
    size = (max(1, round(gray.shape[1] * scale)), max(1, round(gray.shape[0] * scale)))
    return cv2.resize(gray, size, interpolation=cv2.INTER_AREA)
