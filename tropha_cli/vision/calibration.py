"""Camera calibration from board detections: solve, reject outlier views, judge the coverage.

Pure computation: detections (corner pixels and board points per view) go in, a
:class:`CalibrationResult` comes out. Reading images, video or a camera is the caller's job.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from tropha_cli.errors import DataError, InputError
from tropha_cli.vision.boards import BoardDetection, BoardSpec, ChessboardSpec
from tropha_cli.vision.camera import CameraModel

# Fewest views OpenCV's planar calibration can solve with a full pinhole + distortion model.
MIN_VIEWS = 3
# Fewest corners for a view to count: 6 points of a plane fix its homography with redundancy.
MIN_POINTS_PER_VIEW = 6
# Below this many views the solve works but is weakly constrained (OpenCV's tutorial asks for at
# least 10 good views).
RECOMMENDED_VIEWS = 10
# A view whose RMS reprojection error exceeds OUTLIER_FACTOR x the median view's error (and at
# least OUTLIER_FLOOR_PX) is rejected, worst first, re-solving after each rejection; at most
# MAX_REJECT_FRACTION of the views go.
OUTLIER_FACTOR = 3.0
OUTLIER_FLOOR_PX = 0.5
MAX_REJECT_FRACTION = 0.3
# An overall RMS above this means bad corners, a wrong board size or the wrong model.
HIGH_RMS_PX = 1.0
# A parameter whose standard deviation exceeds this fraction of the focal length is poorly known.
HIGH_STD_FRACTION = 0.01
# ROS camera_calibration's coverage bars (calibrator.py): the span of each per-view parameter
# (x, y, size, skew) over all views, divided by these ranges, capped at 1.
COVERAGE_RANGES = {"x": 0.7, "y": 0.7, "size": 0.4, "skew": 0.5}
# ROS camera_calibration accepts a new view when its parameters differ by more than this
# (sum of absolute differences) from every view kept so far.
DISTINCT_VIEW_DISTANCE = 0.2
# OpenCV's estimateChessboardSharpness documentation: edge width should be below about 3 px.
MAX_EDGE_WIDTH_PX = 3.0
# Cells of the image grid used for the "corners everywhere" fill measure.
FILL_GRID = (8, 6)
# At least this much of that grid should hold a corner for the distortion to be well determined.
MIN_FILL_FRACTION = 0.5

# --model choices -> OpenCV calibration flags and the number of coefficients they estimate.
DISTORTION_MODELS: dict[str, tuple[int, str]] = {
    "none": (
        cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
        "no distortion",
    ),
    "4": (cv2.CALIB_FIX_K3, "k1 k2 p1 p2 (k3 fixed at 0, as Bouguet's toolbox by default)"),
    "5": (0, "k1 k2 p1 p2 k3 (OpenCV's default)"),
    "rational": (cv2.CALIB_RATIONAL_MODEL, "k1 k2 p1 p2 k3 k4 k5 k6 (wide-angle lenses)"),
}
# Names of calibrateCameraExtended's stdDeviationsIntrinsics entries, in order.
INTRINSIC_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")
_COEFFS_BY_MODEL = {"none": 5, "4": 5, "5": 5, "rational": 8}


@dataclass(frozen=True)
class CalibrationView:
    """One image's board detection. image_size: (width, height) pixels."""

    name: str
    detection: BoardDetection
    image_size: tuple[int, int]


@dataclass(frozen=True)
class RejectedView:
    """A view left out of the final solve, and why."""

    name: str
    error_px: float
    threshold_px: float


@dataclass(frozen=True)
class Coverage:
    """How well the views cover the image, like ROS camera_calibration's X / Y / size / skew bars.

    bars: each in 0..1 (1 = enough variation). fill: fraction of an 8 x 6 image grid that holds
    at least one corner of some view.
    """

    bars: dict[str, float]
    fill: float

    @property
    def good(self) -> bool:
        """True when every bar is full and the corners reach most of the image."""
        return all(v >= 1.0 for v in self.bars.values()) and self.fill >= MIN_FILL_FRACTION


@dataclass(frozen=True)
class CalibrationResult:
    """The solved camera and what a person needs to judge it.

    per_view_px: view name -> RMS reprojection error of the views used. residuals_px: view name
    -> (N, 2) float64 observed minus projected corners. std: parameter name -> standard deviation
    (pixels for fx fy cx cy, unitless for distortion).
    """

    camera: CameraModel
    rms_px: float
    std: dict[str, float]
    per_view_px: dict[str, float]
    residuals_px: dict[str, np.ndarray]
    rejected: list[RejectedView]
    coverage: Coverage
    model: str
    warnings: list[str] = field(default_factory=list)

    @property
    def used(self) -> list[str]:
        """Names of the views in the final solve."""
        return list(self.per_view_px)


def calibrate(
    views: Sequence[CalibrationView],
    *,
    model: str = "5",
    reject_outliers: bool = True,
    camera_name: str = "",
) -> CalibrationResult:
    """Calibrate a camera from board detections, rejecting outlier views iteratively.

    Raises DataError when the views have different image sizes or fewer than 3 are usable.
    """
    if model not in DISTORTION_MODELS:
        raise InputError(
            f"unknown distortion model {model!r}",
            hint=f"use --model with one of {', '.join(DISTORTION_MODELS)}",
        )
    _check_sizes(views)
    usable = [v for v in views if len(v.detection) >= MIN_POINTS_PER_VIEW]
    if len(usable) < MIN_VIEWS:
        names = ", ".join(v.name for v in views) or "none"
        raise DataError(
            f"only {len(usable)} usable view(s) with a board (of: {names}); calibration needs at least {MIN_VIEWS}",
            hint="add more images that show the whole board, tilted and at different places in the image",
        )
    image_size = usable[0].image_size
    active = list(usable)
    rejected: list[RejectedView] = []
    max_rejects = int(len(usable) * MAX_REJECT_FRACTION)
    while True:
        solution = _solve(active, image_size, model)
        errors = solution.per_view_px
        if not reject_outliers or len(rejected) >= max_rejects or len(active) <= MIN_VIEWS:
            break
        threshold = max(OUTLIER_FACTOR * float(np.median(errors)), OUTLIER_FLOOR_PX)
        worst = int(np.argmax(errors))
        if errors[worst] <= threshold:
            break
        rejected.append(RejectedView(active[worst].name, float(errors[worst]), threshold))
        del active[worst]

    camera = CameraModel(
        solution.camera_matrix,
        solution.dist_coeffs,
        image_size,
        name=camera_name,
        rms_px=solution.rms_px,
    )
    n_estimated = 4 + _COEFFS_BY_MODEL[model]
    # Fixed coefficients (k3 in model 4, all in model none) have a standard deviation of exactly 0.
    std = {
        name: float(s)
        for name, s in zip(INTRINSIC_NAMES[:n_estimated], solution.std, strict=False)
        if s > 0 or name in ("fx", "fy", "cx", "cy")
    }
    per_view = {v.name: float(e) for v, e in zip(active, solution.per_view_px, strict=True)}
    residuals = dict(zip((v.name for v in active), solution.residuals_px, strict=True))
    cover = coverage([v.detection for v in active], image_size)
    result = CalibrationResult(
        camera=camera,
        rms_px=solution.rms_px,
        std=std,
        per_view_px=per_view,
        residuals_px=residuals,
        rejected=rejected,
        coverage=cover,
        model=model,
    )
    result.warnings.extend(quality_warnings(result))
    return result


POOR_COVERAGE = 0.8  # below this share of a coverage bar's goal the warning says "poor"


def quality_warnings(result: CalibrationResult) -> list[str]:
    """Plain-language warnings: few views, high RMS, poor coverage, uncertain parameters."""
    warnings = []
    n = len(result.per_view_px)
    if n < RECOMMENDED_VIEWS:
        warnings.append(
            f"only {n} views used; {RECOMMENDED_VIEWS} or more give a well-constrained calibration"
        )
    if result.rms_px > HIGH_RMS_PX:
        warnings.append(
            f"RMS reprojection error {result.rms_px:.2f} px is above {HIGH_RMS_PX:g} px: check the "
            "board size and square size, blurred images, or try --model rational"
        )
    hints = {
        "x": "move the board to the left and right edges of the image",
        "y": "move the board to the top and bottom edges of the image",
        "size": "take views with the board both near (filling the image) and far",
        "skew": "tilt the board more in some views (up to about 45 degrees)",
    }
    for bar, value in result.coverage.bars.items():
        if value < 1.0:  # ROS's calibrator asks for every bar full before it calibrates
            quality = "poor" if value < POOR_COVERAGE else "nearly enough"
            warnings.append(
                f"{quality} {bar} coverage ({value:.0%} of what ROS's calibrator asks for): "
                f"{hints[bar]}"
            )
    if result.coverage.fill < MIN_FILL_FRACTION:
        warnings.append(
            f"corners cover only {result.coverage.fill:.0%} of the image: distortion near the "
            "edges is extrapolated; add views with the board in the corners"
        )
    f = min(result.camera.fx, result.camera.fy)
    for name in ("fx", "fy", "cx", "cy"):
        s = result.std.get(name)
        if s is not None and s > HIGH_STD_FRACTION * f:
            warnings.append(f"{name} is uncertain (std {s:.1f} px): add more varied views")
    return warnings


def view_parameters(
    detection: BoardDetection, image_size: tuple[int, int]
) -> tuple[float, float, float, float]:
    """ROS camera_calibration's (x, y, size, skew) of one view, each in 0..1.

    x, y: board centre, with the image shrunk by half the board so large boards can still span
    0..1; size: sqrt(board area / image area); skew: how far the board's corner angle is from 90
    degrees (1 = 45 degrees or more).
    """
    width, height = image_size
    outside = _outside_corners(detection)
    area = _quad_area(outside)
    border = math.sqrt(area)
    mean_x, mean_y = detection.corners_px.mean(axis=0)
    p_x = min(1.0, max(0.0, (mean_x - border / 2) / max(width - border, 1e-9)))
    p_y = min(1.0, max(0.0, (mean_y - border / 2) / max(height - border, 1e-9)))
    p_size = math.sqrt(area / (width * height))
    up_left, up_right, down_right, _ = outside
    skew = min(1.0, 2.0 * abs(math.pi / 2 - _angle(up_left, up_right, down_right)))
    return (p_x, p_y, p_size, skew)


def coverage(detections: Sequence[BoardDetection], image_size: tuple[int, int]) -> Coverage:
    """Coverage bars over all views and the fraction of image cells reached by corners."""
    params = np.array([view_parameters(d, image_size) for d in detections])
    bars = {}
    for i, name in enumerate(COVERAGE_RANGES):
        span = float(params[:, i].max() - params[:, i].min()) if len(params) else 0.0
        bars[name] = min(span / COVERAGE_RANGES[name], 1.0)
    cells_x, cells_y = FILL_GRID
    filled = np.zeros((cells_y, cells_x), dtype=bool)
    width, height = image_size
    for d in detections:
        cx = np.clip((d.corners_px[:, 0] / width * cells_x).astype(int), 0, cells_x - 1)
        cy = np.clip((d.corners_px[:, 1] / height * cells_y).astype(int), 0, cells_y - 1)
        filled[cy, cx] = True
    return Coverage(bars, float(filled.mean()))


class ViewSelector:
    """Keeps video or live frames that are sharp and differ from every frame kept (ROS's rule)."""

    def __init__(self, image_size: tuple[int, int], min_distance: float = DISTINCT_VIEW_DISTANCE):
        self.image_size = image_size
        self.min_distance = min_distance
        self.kept: list[tuple[float, float, float, float]] = []

    def offer(self, detection: BoardDetection, edge_width_px: float | None) -> str | None:
        """Keep the view (None) or say why not: ``"blurred"`` or ``"similar"``."""
        if edge_width_px is not None and edge_width_px > MAX_EDGE_WIDTH_PX:
            return "blurred"
        params = view_parameters(detection, self.image_size)
        if self.kept:
            distance = min(
                sum(abs(a - b) for a, b in zip(params, k, strict=True)) for k in self.kept
            )
            if distance <= self.min_distance:
                return "similar"
        self.kept.append(params)
        return None


def edge_width_px(gray: np.ndarray, spec: BoardSpec, detection: BoardDetection) -> float | None:
    """Width of the black-to-white transition in pixels (OpenCV's chessboard sharpness), or None.

    Only full chessboard detections can be measured; ChArUco views return None.
    """
    if not isinstance(spec, ChessboardSpec) or len(detection) != spec.cols * spec.rows:
        return None
    corners = detection.corners_px.astype(np.float32).reshape(-1, 1, 2)
    # Returns (Scalar(average edge width, min brightness, max brightness, 0), per-edge array).
    scalar, _per_edge = cv2.estimateChessboardSharpness(gray, spec.pattern_size, corners)
    return float(scalar[0])


def _check_sizes(views: Sequence[CalibrationView]) -> None:
    sizes: dict[tuple[int, int], list[str]] = {}
    for v in views:
        sizes.setdefault(tuple(v.image_size), []).append(v.name)  # type: ignore[arg-type]
    if len(sizes) > 1:
        parts = [
            f"{w}x{h}: {', '.join(names[:4])}{' ...' if len(names) > 4 else ''}"
            for (w, h), names in sizes.items()
        ]
        raise DataError(
            "images of different sizes in one calibration (" + "; ".join(parts) + ")",
            hint="calibrate each camera / resolution separately; give only images of one size",
        )


@dataclass(frozen=True)
class _Solution:
    rms_px: float
    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    std: np.ndarray
    per_view_px: np.ndarray
    residuals_px: list[np.ndarray]


def _solve(views: Sequence[CalibrationView], image_size: tuple[int, int], model: str) -> _Solution:
    flags, _ = DISTORTION_MODELS[model]
    object_points = [v.detection.object_points_m.astype(np.float32) for v in views]
    image_points = [v.detection.corners_px.astype(np.float32).reshape(-1, 1, 2) for v in views]
    n_coeffs = _COEFFS_BY_MODEL[model]
    # Without CALIB_USE_INTRINSIC_GUESS OpenCV ignores the matrix passed in and initialises the
    # intrinsics from the board homographies itself.
    k0 = np.eye(3)
    dist0 = np.zeros((n_coeffs, 1))
    try:
        rms, k, dist, rvecs, tvecs, std_in, _std_ex, per_view = cv2.calibrateCameraExtended(
            object_points, image_points, image_size, k0, dist0, flags=flags
        )
    except cv2.error as err:
        raise DataError(
            f"the calibration solve failed on {len(views)} views: {str(err).strip().splitlines()[-1]}",
            hint="check --cols/--rows/--square-mm and remove views where the board is barely visible",
        ) from err
    k = np.asarray(k, dtype=np.float64)
    dist = np.asarray(dist, dtype=np.float64).reshape(-1)[:n_coeffs]
    residuals = []
    for obj, img, rvec, tvec in zip(object_points, image_points, rvecs, tvecs, strict=True):
        projected, _ = cv2.projectPoints(obj, rvec, tvec, k, dist)
        residuals.append((img - projected).reshape(-1, 2).astype(np.float64))
    return _Solution(
        float(rms),
        k,
        dist,
        np.asarray(std_in, dtype=np.float64).reshape(-1),
        np.asarray(per_view, dtype=np.float64).reshape(-1),
        residuals,
    )


def _outside_corners(detection: BoardDetection) -> np.ndarray:
    """The detected corners nearest the board's four extremes: up-left, up-right, down-right, down-left."""
    obj = detection.object_points_m[:, :2]
    s, d = obj[:, 0] + obj[:, 1], obj[:, 0] - obj[:, 1]
    picks = [np.argmin(s), np.argmax(d), np.argmax(s), np.argmin(d)]
    return detection.corners_px[picks]


def _quad_area(quad: np.ndarray) -> float:
    a, b, c, d = quad
    p, q = c - a, d - b  # the diagonals
    return abs(float(p[0] * q[1] - p[1] * q[0])) / 2.0


def _angle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """The angle at b between b->a and b->c, radians."""
    ab, cb = a - b, c - b
    cos = float(np.dot(ab, cb) / max(np.linalg.norm(ab) * np.linalg.norm(cb), 1e-12))
    return math.acos(max(-1.0, min(1.0, cos)))


def report_figures(
    result: CalibrationResult, detections: dict[str, BoardDetection]
) -> dict[str, object]:
    """Matplotlib figures for a person to judge the calibration, by file stem.

    ``per_view_error``: RMS error per view (rejected views in red); ``residuals``: every
    corner's residual vector; ``coverage``: all corners of the used views over the image frame
    with the X / Y / size / skew bars. The caller saves them; nothing is written here.
    """
    # Figure objects outside pyplot need no backend: nothing global is switched here.
    from matplotlib.figure import Figure

    figures: dict[str, object] = {}
    names = list(result.per_view_px) + [r.name for r in result.rejected]
    errors = list(result.per_view_px.values()) + [r.error_px for r in result.rejected]
    colours = ["tab:blue"] * len(result.per_view_px) + ["tab:red"] * len(result.rejected)
    fig = Figure(figsize=(max(6.0, 0.35 * len(names) + 2), 3.5), layout="constrained")
    ax = fig.add_subplot()
    ax.bar(range(len(names)), errors, color=colours)
    ax.axhline(
        result.rms_px, color="k", linestyle="--", label=f"overall RMS {result.rms_px:.3f} px"
    )
    ax.set_xticks(range(len(names)), names, rotation=70, fontsize=7)
    ax.set_ylabel("RMS reprojection error (px)")
    ax.set_title("Per-view error (red: rejected as outlier)")
    ax.legend(fontsize=8)
    figures["per_view_error"] = fig

    fig = Figure(figsize=(5.0, 5.0), layout="constrained")
    ax = fig.add_subplot()
    for name, res in result.residuals_px.items():
        ax.scatter(res[:, 0], res[:, 1], s=4, label=name)
    limit = max(0.5, max(float(np.abs(r).max()) for r in result.residuals_px.values()) * 1.1)
    ax.set_xlim(-limit, limit)
    ax.set_ylim(-limit, limit)
    ax.set_aspect("equal")
    ax.axhline(0, color="0.7", lw=0.5)
    ax.axvline(0, color="0.7", lw=0.5)
    ax.set_xlabel("x residual (px)")
    ax.set_ylabel("y residual (px)")
    ax.set_title("Residuals, observed - projected")
    figures["residuals"] = fig

    width, height = result.camera.image_size
    fig = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax, bars_ax = fig.subplots(1, 2, width_ratios=[2, 1])
    for name in result.per_view_px:
        pts = detections[name].corners_px
        ax.scatter(pts[:, 0], pts[:, 1], s=2)
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)
    ax.set_aspect("equal")
    ax.set_title(f"Corners of all used views (grid fill {result.coverage.fill:.0%})")
    labels = list(result.coverage.bars)
    values = [result.coverage.bars[k] for k in labels]
    bars_ax.barh(labels, values, color=["tab:green" if v >= 1 else "tab:orange" for v in values])
    bars_ax.set_xlim(0, 1)
    bars_ax.invert_yaxis()
    bars_ax.set_title("Coverage (as ROS calibrator)")
    figures["coverage"] = fig
    return figures
