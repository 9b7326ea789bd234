"""The docking marker: its spec, its time-bounded detection and its pose in the camera frame.

Marker specs, as the CLI takes them (sizes in millimetres):

    chessboard:7x6:20               7 x 6 INNER corners, 20 mm squares
    charuco:5x7:30:22[:DICT_4X4_50] 5 x 7 squares, 30 mm squares, 22 mm ArUco markers
    apriltag:36h11:3:80             AprilTag family 36h11, id 3, 80 mm black square

The marker frame M: x along each row of corners, y from row to row, z = x cross y the board's
normal (pointing away from a camera that sees the printed side). A chessboard has its origin at
its first inner corner, a ChArUco board at its outer top-left corner (OpenCV's CharucoBoard
frame), an AprilTag at its centre.

Pose: IPPE (``cv2.solvePnPGeneric``, ``SOLVEPNP_IPPE``) gives both solutions of the planar
pose; their reprojection-error ratio tells whether the pose is ambiguous; the best one is
refined with Levenberg-Marquardt (``cv2.solvePnPRefineLM``).
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from tropha_cli.errors import InputError
from tropha_cli.geometry.transforms import make_transform
from tropha_cli.vision.boards import (
    BoardDetection,
    BoardSearch,
    CharucoSpec,
    ChessboardSpec,
    continues_beyond,
    refine_corners,
    search_board,
)
from tropha_cli.vision.budgets import FRAME_TIMEOUT_MS, IMAGE_FILE_TIMEOUT_MS, MAX_TIMEOUT_MS
from tropha_cli.vision.camera import CameraModel

# A planar pose counts as ambiguous when the second IPPE solution reprojects less than this many
# times worse than the best. Heuristic: with ~0.1 px corner noise a wrong flip of a well-seen
# marker reprojects several times worse; below 2x noise alone can swap the two.
AMBIGUITY_RATIO = 2.0
# Default bound on the detection time of one video or live frame (the worst case with
# no marker is 100 ms for the whole pose, detection included); an image file gets more
# (budgets.IMAGE_FILE_TIMEOUT_MS), as in calibration.
DEFAULT_TIMEOUT_MS = FRAME_TIMEOUT_MS
# The full-resolution fallback search only starts while less than this share of the budget is
# spent, so that it (a few ms on a frame with a board) ends within the budget.
FULL_RES_BUDGET_SHARE = 0.75
# Border added around the image for the fallback search (about one square of a far marker).
FALLBACK_PAD_PX = 16
# solvePnPRefineLM stop rule: 20 iterations or a step below machine precision (OpenCV default).
REFINE_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 20, float(np.finfo(float).eps))

APRILTAG_FAMILIES = {
    "16h5": "DICT_APRILTAG_16h5",
    "25h9": "DICT_APRILTAG_25h9",
    "36h10": "DICT_APRILTAG_36h10",
    "36h11": "DICT_APRILTAG_36h11",
}

SPEC_HINT = (
    "write chessboard:COLSxROWS:SQUARE_MM (inner corners), "
    "charuco:SQUARES_XxSQUARES_Y:SQUARE_MM:MARKER_MM[:DICT] or apriltag:FAMILY:ID:SIZE_MM, "
    "e.g. --marker chessboard:7x6:20"
)


@dataclass(frozen=True)
class AprilTagSpec:
    """One AprilTag: its family (``36h11`` ...), id and the side of its black square in metres."""

    family: str
    tag_id: int
    size_m: float

    @property
    def dictionary(self) -> str:
        """The cv2.aruco dictionary name of the family."""
        return APRILTAG_FAMILIES[self.family]

    @property
    def object_points_m(self) -> np.ndarray:
        """The four corners (4, 3) float64 in cv2.aruco order: top-left, top-right, bottom-right, bottom-left."""
        h = self.size_m / 2
        return np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])

    def describe(self) -> str:
        """Human-readable spec."""
        return f"AprilTag {self.family} id {self.tag_id}, {self.size_m * 1e3:g} mm"


MarkerSpec = ChessboardSpec | CharucoSpec | AprilTagSpec


@dataclass(frozen=True)
class MarkerPose:
    """The marker's pose in the camera frame, or ``found = False``.

    camera_T_marker: (4, 4) float64, metres (CB_T_M of Eq. 5). reprojection_px: RMS of the
    refined pose. ambiguity_ratio: second / best IPPE reprojection error (inf if only one).
    corners_px: (N, 2) the detected image points used. timed_out (with found = False): the
    search was cut short by its time budget, so the marker may be there after all.
    """

    found: bool
    camera_T_marker: np.ndarray | None = None
    reprojection_px: float = math.nan
    ambiguous: bool = False
    ambiguity_ratio: float = math.inf
    alternative_T_marker: np.ndarray | None = None
    corners_px: np.ndarray | None = None
    timed_out: bool = False

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation of the marker frame in the camera frame."""
        return self._require()[:3, :3]

    @property
    def translation_m(self) -> np.ndarray:
        """(3,) marker origin in the camera frame, metres."""
        return self._require()[:3, 3]

    def _require(self) -> np.ndarray:
        if self.camera_T_marker is None:
            raise ValueError("no marker was found")
        return self.camera_T_marker

    def to_json(self) -> dict:
        """The pose as the CLI prints it: mm, 3x3 rotation, reprojection error in pixels."""
        if not self.found:
            return {"found": False, "timed_out": self.timed_out}
        return {
            "found": True,
            "rotation": self.rotation.tolist(),
            "translation_mm": (self.translation_m * 1000).tolist(),
            "reprojection_px": self.reprojection_px,
            "ambiguous": self.ambiguous,
            "ambiguity_ratio": None if math.isinf(self.ambiguity_ratio) else self.ambiguity_ratio,
            "points": 0 if self.corners_px is None else int(self.corners_px.shape[0]),
        }


def parse_marker_spec(text: str, option: str = "--marker") -> MarkerSpec:
    """Parse a marker spec such as ``chessboard:7x6:20`` (see the module doc), or raise InputError."""
    parts = text.strip().split(":")
    kind = parts[0].lower()
    try:
        if kind == "chessboard" and len(parts) == 3:
            cols, rows = _grid(parts[1])
            return ChessboardSpec(cols, rows, _mm(parts[2]) / 1000)
        if kind == "charuco" and len(parts) in (4, 5):
            squares_x, squares_y = _grid(parts[1])
            dictionary = parts[4].upper() if len(parts) == 5 else "DICT_4X4_50"
            if not dictionary.startswith("DICT_"):
                dictionary = "DICT_" + dictionary
            return CharucoSpec(
                squares_x, squares_y, _mm(parts[2]) / 1000, _mm(parts[3]) / 1000, dictionary
            )
        if kind == "apriltag" and len(parts) == 4:
            family = parts[1].lower().removeprefix("tag")
            if family not in APRILTAG_FAMILIES:
                raise ValueError(
                    f"unknown AprilTag family {parts[1]!r} (one of {', '.join(APRILTAG_FAMILIES)})"
                )
            tag_id = int(parts[2])
            tags = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, APRILTAG_FAMILIES[family]))
            if not 0 <= tag_id < tags.bytesList.shape[0]:
                raise ValueError(
                    f"tag id {tag_id} is outside 0..{tags.bytesList.shape[0] - 1} of {family}"
                )
            return AprilTagSpec(family, tag_id, _mm(parts[3]) / 1000)
    except ValueError as err:
        raise InputError(f"{option} {text!r} does not parse: {err}", hint=SPEC_HINT) from None
    raise InputError(f"{option} {text!r} does not parse as a marker spec", hint=SPEC_HINT)


def format_marker_spec(spec: MarkerSpec) -> str:
    """The spec text that :func:`parse_marker_spec` reads back as ``spec``."""
    if isinstance(spec, ChessboardSpec):
        return f"chessboard:{spec.cols}x{spec.rows}:{spec.square_m * 1000:g}"
    if isinstance(spec, CharucoSpec):
        return (
            f"charuco:{spec.squares_x}x{spec.squares_y}:{spec.square_m * 1000:g}:"
            f"{spec.marker_m * 1000:g}:{spec.dictionary}"
        )
    return f"apriltag:{spec.family}:{spec.tag_id}:{spec.size_m * 1000:g}"


def timed_out_hint(timeout_ms: float) -> str:
    """What to do when a marker search ran out of time: give it more.

    The suggestion is four times the budget, and at least an image file's budget (2 s, which
    covers every detector stage of a 1280 x 960 image): a 1 ms budget raised to 4 ms still
    times out, and a user should not have to climb there in steps.
    """
    suggested_ms = min(max(4 * timeout_ms, IMAGE_FILE_TIMEOUT_MS), MAX_TIMEOUT_MS)
    return (
        f"raise --timeout-ms (now {timeout_ms:g}), e.g. --timeout-ms {suggested_ms:g}; "
        "the slower detector stages only run when the budget leaves room for them"
    )


def is_symmetric(spec: MarkerSpec) -> bool:
    """Whether the marker looks the same turned by 180 degrees (a chessboard with even cols + rows)."""
    return isinstance(spec, ChessboardSpec) and (spec.cols + spec.rows) % 2 == 0


def _grid(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match:
        raise ValueError(f"size {text!r} is not COLSxROWS")
    return int(match.group(1)), int(match.group(2))


def _mm(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"size {text!r} mm must be a positive number")
    return value


def search_marker(
    gray: np.ndarray,
    spec: MarkerSpec,
    *,
    timeout_ms: float = DEFAULT_TIMEOUT_MS,
    clock: Callable[[], float] = time.perf_counter,
) -> BoardSearch:
    """The marker's image and marker points, or None and whether the time budget cut it short.

    gray: (H, W) uint8. ``clock`` (seconds) is read only to keep within ``timeout_ms``.
    """
    if isinstance(spec, AprilTagSpec):
        return BoardSearch(_detect_apriltag(gray, spec))
    start = clock()
    search = search_board(gray, spec, timeout_ms=timeout_ms, clock=clock)
    detection, timed_out = search.detection, search.timed_out
    if detection is None and isinstance(spec, ChessboardSpec):
        if (clock() - start) * 1e3 < timeout_ms * FULL_RES_BUDGET_SHARE:
            detection = _full_resolution_chessboard(gray, spec)
        else:
            timed_out = True
    if detection is not None and isinstance(spec, ChessboardSpec) and not is_symmetric(spec):
        detection = _orient_chessboard(gray, spec, detection)
    return BoardSearch(detection, timed_out=detection is None and timed_out)


def detect_marker(
    gray: np.ndarray,
    spec: MarkerSpec,
    *,
    timeout_ms: float = DEFAULT_TIMEOUT_MS,
    clock: Callable[[], float] = time.perf_counter,
) -> BoardDetection | None:
    """The marker's image points and matching marker points, or None; bounded in time."""
    return search_marker(gray, spec, timeout_ms=timeout_ms, clock=clock).detection


def _full_resolution_chessboard(gray: np.ndarray, spec: ChessboardSpec) -> BoardDetection | None:
    """The quad detector at full resolution, for boards the half-size search loses.

    A marker far away has squares of ~10 px, ~5 px in detect_board's half-resolution search,
    where the quad detector loses them; at full size it finds them in a few ms. A board whose
    white margin is cut by the image border leaves the quad detector searching for hundreds of
    ms; a replicated border restores the margin and it finds the board quickly. The fast check
    makes a frame without a board return at once.
    """
    if not cv2.checkChessboard(gray, spec.pattern_size):
        return None
    pad = FALLBACK_PAD_PX
    padded = cv2.copyMakeBorder(gray, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    found, corners = cv2.findChessboardCorners(padded, spec.pattern_size, flags=flags)
    if not found or corners is None:
        return None
    coarse = corners.reshape(-1, 2).astype(np.float64) - pad
    height, width = gray.shape
    if np.any(coarse < 0) or np.any(coarse[:, 0] > width - 1) or np.any(coarse[:, 1] > height - 1):
        return None  # a corner in the padding is not a corner of the image
    refined = refine_corners(gray, coarse, spec.pattern_size)
    if continues_beyond(gray, refined, spec.pattern_size):
        return None
    ids = np.arange(spec.cols * spec.rows, dtype=np.int64)
    return BoardDetection(refined, ids, spec.object_points_m)


def _orient_chessboard(
    gray: np.ndarray, spec: ChessboardSpec, detection: BoardDetection
) -> BoardDetection:
    """Put corner 0 at the board's end whose outer corner square is dark.

    The corner detector may return the grid in either of its two 180-degree orders; a board
    with odd cols + rows has a dark outer square at one end of its diagonal and a light one at
    the other, which fixes the order (docs/design.md, "Coil alignment").
    """
    grid = detection.corners_px.reshape(spec.rows, spec.cols, 2)

    def outer_square_level(
        corner: np.ndarray, along_row: np.ndarray, along_col: np.ndarray
    ) -> float:
        # The centre of the square diagonally outside the grid corner: half a step back along both.
        centre = corner - 0.5 * (along_row - corner) - 0.5 * (along_col - corner)
        x = int(round(float(np.clip(centre[0], 0, gray.shape[1] - 1))))
        y = int(round(float(np.clip(centre[1], 0, gray.shape[0] - 1))))
        return float(gray[max(0, y - 1) : y + 2, max(0, x - 1) : x + 2].mean())

    first = outer_square_level(grid[0, 0], grid[0, 1], grid[1, 0])
    last = outer_square_level(grid[-1, -1], grid[-1, -2], grid[-2, -1])
    if first <= last:
        return detection
    return BoardDetection(
        detection.corners_px[::-1].copy(), detection.ids, detection.object_points_m
    )


def _detect_apriltag(gray: np.ndarray, spec: AprilTagSpec) -> BoardDetection | None:
    # ArUco/AprilTag detection time grows with the number of contours, not combinatorially.
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, spec.dictionary))
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(dictionary, params)
    corners, ids, _rejected = detector.detectMarkers(gray)
    if ids is None:
        return None
    for tag_corners, tag_id in zip(corners, ids.reshape(-1), strict=True):
        if int(tag_id) == spec.tag_id:
            return BoardDetection(
                np.asarray(tag_corners, dtype=np.float64).reshape(4, 2),
                np.arange(4, dtype=np.int64),
                spec.object_points_m,
            )
    return None


def solve_marker_pose(detection: BoardDetection, camera: CameraModel) -> MarkerPose:
    """The marker pose from its detected points: both IPPE solutions, the best one refined.

    Needs at least 4 points on the marker plane (z = 0).
    """
    image_pts = np.ascontiguousarray(detection.corners_px, dtype=np.float64).reshape(-1, 1, 2)
    object_pts = np.ascontiguousarray(detection.object_points_m, dtype=np.float64).reshape(-1, 1, 3)
    if image_pts.shape[0] < 4:
        return MarkerPose(found=False)
    count, rvecs, tvecs, errors = cv2.solvePnPGeneric(
        object_pts, image_pts, camera.camera_matrix, camera.dist_coeffs, flags=cv2.SOLVEPNP_IPPE
    )
    if count == 0:
        return MarkerPose(found=False)
    errs = np.asarray(errors, dtype=np.float64).reshape(-1)
    order = np.argsort(errs)
    best = int(order[0])
    rvec = np.asarray(rvecs[best], dtype=np.float64).reshape(3, 1).copy()
    tvec = np.asarray(tvecs[best], dtype=np.float64).reshape(3, 1).copy()
    rvec, tvec = cv2.solvePnPRefineLM(
        object_pts, image_pts, camera.camera_matrix, camera.dist_coeffs, rvec, tvec, REFINE_CRITERIA
    )
    projected, _ = cv2.projectPoints(
        object_pts, rvec, tvec, camera.camera_matrix, camera.dist_coeffs
    )
    rms_px = float(np.sqrt(np.mean(np.sum((projected - image_pts) ** 2, axis=2))))

    alternative = None
    ratio = math.inf
    if count > 1:
        second = int(order[1])
        alternative = _to_transform(rvecs[second], tvecs[second])
        # IPPE's errors are RMS reprojection errors; guard against an exact fit (zero noise).
        ratio = float(errs[second] / max(errs[best], 1e-12))
    return MarkerPose(
        found=True,
        camera_T_marker=_to_transform(rvec, tvec),
        reprojection_px=rms_px,
        ambiguous=ratio < AMBIGUITY_RATIO,
        ambiguity_ratio=ratio,
        alternative_T_marker=alternative,
        corners_px=detection.corners_px,
    )


def estimate_marker_pose(
    gray: np.ndarray,
    spec: MarkerSpec,
    camera: CameraModel,
    *,
    timeout_ms: float = DEFAULT_TIMEOUT_MS,
    clock: Callable[[], float] = time.perf_counter,
) -> MarkerPose:
    """Detect the marker in a grey image and solve its pose; ``found = False`` if it is not there.

    gray: (H, W) uint8 of the camera's image size. ``timed_out`` tells a search cut short by
    ``timeout_ms`` from one that ran to its end.
    """
    if gray.ndim != 2:
        raise ValueError(f"expected a (H, W) grey image, got shape {gray.shape}")
    search = search_marker(gray, spec, timeout_ms=timeout_ms, clock=clock)
    if search.detection is None:
        return MarkerPose(found=False, timed_out=search.timed_out)
    return solve_marker_pose(search.detection, camera)


def _to_transform(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    rotation, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))
    return make_transform(rotation, np.asarray(tvec, dtype=np.float64).reshape(3))
