"""Calibration: recovery of a known camera, outlier rejection, coverage, bad input, real data."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest

from tropha_cli.errors import DataError, InputError
from tropha_cli.vision.boards import BoardDetection, ChessboardSpec, detect_board
from tropha_cli.vision.calibration import (
    MAX_EDGE_WIDTH_PX,
    CalibrationView,
    ViewSelector,
    calibrate,
    coverage,
    report_figures,
)

SIZE = (640, 480)
TRUE_K = np.array([[600.0, 0.0, 322.0], [0.0, 598.0, 236.0], [0.0, 0.0, 1.0]])
TRUE_DIST = np.array([-0.25, 0.08, 0.001, -0.0005, 0.0])
SPEC = ChessboardSpec(9, 6, 0.025)


def synthetic_views(
    n=15, noise_px=0.1, seed=1, spread=1.0, dist=TRUE_DIST
) -> list[CalibrationView]:
    """Board views projected through the true camera at random poses, corners + Gaussian noise."""
    rng = np.random.default_rng(seed)
    obj = SPEC.object_points_m
    centre = obj.mean(axis=0)
    views = []
    while len(views) < n:
        rvec = rng.uniform(-0.6, 0.6, 3) * np.array([1, 1, 0.5])
        z = rng.uniform(0.35, 0.7)
        x, y = rng.uniform(-0.5, 0.5, 2) * spread * z * np.array([0.9, 0.6])
        rot, _ = cv2.Rodrigues(rvec)
        tvec = np.array([x, y, z]) - rot @ centre
        pts, _ = cv2.projectPoints(obj, rvec, tvec, TRUE_K, dist)
        pts = pts.reshape(-1, 2) + rng.normal(0, noise_px, (len(obj), 2))
        if (pts < 5).any() or (pts[:, 0] > SIZE[0] - 5).any() or (pts[:, 1] > SIZE[1] - 5).any():
            continue
        detection = BoardDetection(pts, np.arange(len(obj)), obj)
        views.append(CalibrationView(f"v{len(views):02d}", detection, SIZE))
    return views


def test_recovers_known_camera():
    result = calibrate(synthetic_views(n=25, spread=1.4))
    k = result.camera.camera_matrix
    for i, j in [(0, 0), (1, 1), (0, 2), (1, 2)]:
        assert abs(k[i, j] - TRUE_K[i, j]) / TRUE_K[i, j] < 0.003
    # OpenCV's RMS is over the 2-D error: sqrt(2) x the per-axis noise we added.
    assert result.rms_px == pytest.approx(0.1 * np.sqrt(2), rel=0.15)
    assert not result.rejected
    # The standard deviations are honest: the true value lies within 4 sigma.
    assert abs(result.camera.fx - TRUE_K[0, 0]) < 4 * result.std["fx"]
    assert set(result.std) == {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"}
    assert "k3" not in calibrate(synthetic_views(n=8), model="4").std  # fixed, not estimated
    assert len(result.residuals_px["v00"]) == 54


def test_outlier_view_is_rejected_and_named():
    views = synthetic_views(n=12)
    rng = np.random.default_rng(9)
    bad = views[4]
    noisy = bad.detection.corners_px + rng.normal(0, 3.0, bad.detection.corners_px.shape)
    views[4] = CalibrationView(
        bad.name, BoardDetection(noisy, bad.detection.ids, bad.detection.object_points_m), SIZE
    )
    result = calibrate(views)
    assert [r.name for r in result.rejected] == ["v04"]
    assert result.rejected[0].error_px > result.rejected[0].threshold_px
    assert "v04" not in result.used
    kept = calibrate(views, reject_outliers=False)
    assert "v04" in kept.used and kept.rms_px > result.rms_px


@pytest.mark.parametrize(("model", "count"), [("none", 5), ("4", 5), ("5", 5), ("rational", 8)])
def test_distortion_model_choice(model, count):
    result = calibrate(synthetic_views(n=10), model=model)
    assert result.camera.dist_coeffs.size == count
    if model == "none":
        assert not result.camera.dist_coeffs.any()
        # The lens does distort: a distortion-free model fits far worse than the noise.
        assert result.rms_px > 3 * calibrate(synthetic_views(n=10)).rms_px
    if model == "4":
        assert result.camera.dist_coeffs[4] == 0.0


def test_unknown_model():
    with pytest.raises(InputError, match="distortion model"):
        calibrate(synthetic_views(n=4), model="fisheye")


def test_poor_coverage_is_warned():
    centred = calibrate(synthetic_views(n=10, spread=0.0, seed=3))
    assert centred.coverage.bars["x"] < 1.0 and not centred.coverage.good
    x_bar = centred.coverage.bars["x"]
    word = "poor" if x_bar < 0.8 else "nearly enough"
    assert any(w.startswith(f"{word} x coverage ({x_bar:.0%} of what") for w in centred.warnings)
    spread = coverage([v.detection for v in synthetic_views(n=25, spread=1.6, seed=4)], SIZE)
    assert spread.bars["x"] > centred.coverage.bars["x"]
    assert spread.fill > centred.coverage.fill


def test_few_views_warn_and_too_few_fail():
    result = calibrate(synthetic_views(n=5))
    assert any("only 5 views" in w for w in result.warnings)
    with pytest.raises(DataError, match="only 2 usable") as info:
        calibrate(synthetic_views(n=2))
    assert "v00" in info.value.message and info.value.hint


def test_images_of_different_sizes_fail_naming_them():
    views = synthetic_views(n=4)
    odd = views[1]
    views[1] = CalibrationView("big.png", odd.detection, (1280, 960))
    with pytest.raises(DataError, match=re.escape("1280x960: big.png")) as info:
        calibrate(views)
    assert "640x480" in info.value.message


def test_view_selector_keeps_distinct_sharp_views():
    views = synthetic_views(n=3, seed=5)
    selector = ViewSelector(SIZE)
    assert selector.offer(views[0].detection, 1.5) is None
    assert selector.offer(views[0].detection, 1.5) == "similar"
    assert selector.offer(views[1].detection, MAX_EDGE_WIDTH_PX + 1) == "blurred"
    assert selector.offer(views[1].detection, None) is None
    assert len(selector.kept) == 2


def test_report_figures_are_built():
    views = synthetic_views(n=6)
    result = calibrate(views)
    figures = report_figures(result, {v.name: v.detection for v in views})
    assert set(figures) == {"per_view_error", "residuals", "coverage"}


def _detect_all(paths, spec):
    views = []
    for path in paths:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        detection = detect_board(gray, spec, timeout_ms=2000)
        if detection is not None:
            views.append(CalibrationView(path.name, detection, (gray.shape[1], gray.shape[0])))
    return views


@pytest.fixture(scope="module")
def opencv_left_views(real_data):
    folder = real_data / "calib" / "opencv_samples"
    paths = sorted(folder.glob("left[0-9][0-9].jpg"))
    assert len(paths) == 13  # left01..left14 without left10
    # Square size 1 as in OpenCV's test: the intrinsics do not depend on it.
    return _detect_all(paths, ChessboardSpec(9, 6, 1.0))


@pytest.mark.realdata
def test_opencv_left_images_match_opencv_reference(opencv_left_views):
    # Reference: opencv/opencv modules/python/test/test_calibration.py (REFERENCE.md in the data).
    ref_rms = 0.196334638034
    ref_k = np.array([[532.80992189, 0, 342.4952186], [0, 532.93346422, 233.8879292], [0, 0, 1]])
    assert len(opencv_left_views) == 13
    same_procedure = calibrate(opencv_left_views, reject_outliers=False)
    assert abs(same_procedure.rms_px - ref_rms) < 0.01
    assert np.abs(same_procedure.camera.camera_matrix - ref_k).sum() < 10
    # With outlier rejection (the default) the camera must stay within the same bounds.
    default = calibrate(opencv_left_views)
    assert abs(default.rms_px - ref_rms) < 0.01
    assert np.abs(default.camera.camera_matrix - ref_k).sum() < 10


@pytest.mark.realdata
def test_bouguet_images_match_published_result(real_data):
    # Bouguet's Calib_Results for calib_example (REFERENCE.md): est_dist [1 1 1 1 0] = model "4".
    fc = (657.462902987407, 657.946729179114)
    cc = (303.136648967949, 242.569349480213)
    paths = sorted((real_data / "calib" / "bouguet").glob("Image*.tif"))
    assert len(paths) == 20
    views = _detect_all(paths, ChessboardSpec(13, 12, 0.030))
    assert len(views) >= 15
    result = calibrate(views, model="4")
    cam = result.camera
    assert abs(cam.fx - fc[0]) / fc[0] < 0.005
    assert abs(cam.fy - fc[1]) / fc[1] < 0.005
    assert abs(cam.cx - cc[0]) < 3 and abs(cam.cy - cc[1]) < 3


@pytest.mark.realdata
def test_edge_width_grows_with_blur(real_data):
    from tropha_cli.vision.calibration import edge_width_px

    gray = cv2.imread(
        str(real_data / "calib" / "opencv_samples" / "left01.jpg"), cv2.IMREAD_GRAYSCALE
    )
    widths = []
    for sigma in (0.0, 2.0):
        image = cv2.GaussianBlur(gray, (0, 0), sigma) if sigma else gray
        detection = detect_board(image, SPEC, timeout_ms=2000)
        assert detection is not None
        widths.append(edge_width_px(image, SPEC, detection))
    assert widths[0] < MAX_EDGE_WIDTH_PX < widths[1]


# Renderer case (issue 3, section 4): 640x480, f about 600 px, barrel distortion, blur and noise.
RENDER_K = np.array([[600.0, 0.0, 321.3], [0.0, 601.2, 238.7], [0.0, 0.0, 1.0]])
RENDER_DIST = (-0.28, 0.09, 0.0012, -0.0008, -0.01)
# Sensor noise of 6 grey levels after a 0.7 px blur moves the detected corners by about 0.1 px
# RMS (measured below, against the renderer's projected truth).
RENDER_BLUR_PX = 0.7
RENDER_NOISE = 6.0


def test_recovers_rendered_camera_within_0_3_percent():
    from tropha_cli.sim.world.prepare import board_views
    from tropha_cli.vision.camera import CameraModel

    camera = CameraModel(RENDER_K, np.asarray(RENDER_DIST), SIZE)
    views, errors = [], []
    rendered = board_views(camera, 20, 0, board=(9, 6, 0.025), blur_px=RENDER_BLUR_PX,
                           noise_sigma=RENDER_NOISE)  # fmt: skip
    for i, (image, truth) in enumerate(rendered):
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        detection = detect_board(gray, SPEC, timeout_ms=2000)
        if detection is None:
            continue
        # 9 x 6 is odd x even: the detector reports the renderer's corner order, never the
        # 180-degree flip (a flipped view would show here as corner errors of many pixels).
        errors.append(np.linalg.norm(detection.corners_px - truth.markers[0].corners_px, axis=1))
        views.append(CalibrationView(f"r{i:02d}", detection, SIZE))
    assert len(views) >= 15
    corner_rms_px = float(np.sqrt(np.mean(np.concatenate(errors) ** 2)))
    assert 0.05 < corner_rms_px < 0.2  # "noise that moves corners by about 0.1 px"
    result = calibrate(views)
    k = result.camera.camera_matrix
    for i, j in [(0, 0), (1, 1), (0, 2), (1, 2)]:
        assert abs(k[i, j] - RENDER_K[i, j]) / RENDER_K[i, j] < 0.003, (i, j, k[i, j])
