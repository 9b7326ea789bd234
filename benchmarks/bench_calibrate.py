"""Calibration speed and board-detection time bounds, with OpenCV's plain procedure as baseline.

Run ``python benchmarks/bench_calibrate.py``; prints a table and writes bench-out/calibrate.json.

- Calibrating OpenCV's 13 sample images left01..14 (read, detect, solve with outlier rejection);
  target (issue 3, section 4): under 10 s. Baseline in the same run: OpenCV's own test procedure
  (findChessboardCorners at full resolution + cornerSubPix + calibrateCamera).
- detect_board on 640x480 frames WITHOUT a board (real photographs without a chessboard, noise,
  blobs, stripes, a board of another size): worst case and median, against plain
  findChessboardCorners with its default flags on the same frames (the search that can run
  for a long time, opencv#23558). The marker figure (under 100 ms worst case) rests on this.
- detect_board on frames WITH a board (the 26 OpenCV samples): median time per frame.
- The accuracy figures of section 4 (same numbers as the tests assert), for the README.

Needs the shared real data (``TROPHA_TEST_DATA`` or ../shared/data from the project root).
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tropha_cli.vision.boards import ChessboardSpec, detect_board  # noqa: E402
from tropha_cli.vision.calibration import CalibrationView, calibrate  # noqa: E402

TARGET_CALIBRATE_S = 10.0  # issue 3, section 4
TARGET_NO_BOARD_MS = 100.0  # issue 3, section 4 (marker pose, no marker in the frame)
REPEATS = 3
# OpenCV's test: modules/python/test/test_calibration.py
REF_RMS = 0.196334638034
REF_K = np.array([[532.80992189, 0, 342.4952186], [0, 532.93346422, 233.8879292], [0, 0, 1]])
# Bouguet's Calib_Results for calib_example (REFERENCE.md in the data)
BOUGUET_FC = (657.462902987407, 657.946729179114)
BOUGUET_CC = (303.136648967949, 242.569349480213)
SPEC_9X6 = ChessboardSpec(9, 6, 0.025)


def data_dir() -> Path:
    """The shared real data set."""
    env = os.environ.get("TROPHA_TEST_DATA")
    return Path(env) if env else ROOT.parent / "shared" / "data"


def calibrate_tropha(paths: list[Path]) -> tuple[float, Any]:
    """Seconds for read + detect + solve as ``tropha calibrate`` does it, and the result."""
    start = time.perf_counter()
    views = []
    for path in paths:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        detection = detect_board(gray, SPEC_9X6, timeout_ms=2000)
        if detection is not None:
            views.append(CalibrationView(path.name, detection, (gray.shape[1], gray.shape[0])))
    result = calibrate(views)
    return time.perf_counter() - start, result


def calibrate_opencv(paths: list[Path]) -> tuple[float, float]:
    """Seconds for OpenCV's own test procedure, and its RMS."""
    start = time.perf_counter()
    obj, img = [], []
    for path in paths:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        found, corners = cv2.findChessboardCorners(gray, (9, 6))
        if found:
            corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), (3, 30, 0.1))
            obj.append(SPEC_9X6.object_points_m.astype(np.float32))
            img.append(corners)
    rms, *_ = cv2.calibrateCamera(obj, img, (640, 480), None, None)
    return time.perf_counter() - start, float(rms)


def no_board_frames(data: Path) -> list[tuple[str, np.ndarray]]:
    """640x480 grey frames without a 9x6 board."""
    frames: list[tuple[str, np.ndarray]] = []
    samples = data / "calib" / "opencv_samples"
    for name in ("box.png", "box_in_scene.png", "graf1.png", "graf3.png"):
        gray = cv2.imread(str(samples / name), cv2.IMREAD_GRAYSCALE)
        if gray is not None:
            frames.append((name, cv2.resize(gray, (640, 480), interpolation=cv2.INTER_AREA)))
    for path in sorted((data / "coil-100").glob("*.png"))[::60]:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if gray is not None:
            frames.append((path.name, cv2.resize(gray, (640, 480), interpolation=cv2.INTER_LINEAR)))
    # Bouguet's 13x12 board searched as 9x6: a real board of another size, the hard case.
    for path in sorted((data / "calib" / "bouguet").glob("Image*.tif"))[:5]:
        frames.append((f"{path.name} (13x12 board)", cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)))
    rng = np.random.default_rng(0)
    for i in range(5):
        frames.append((f"noise {i}", rng.integers(0, 256, (480, 640), dtype=np.uint8)))
    for sigma in (1.5, 2, 3, 4, 6):
        for i in range(3):
            blobs = cv2.GaussianBlur(
                rng.integers(0, 256, (480, 640), dtype=np.uint8), (0, 0), sigma
            )
            frames.append(
                (f"blobs s{sigma} #{i}", cv2.normalize(blobs, None, 0, 255, cv2.NORM_MINMAX))
            )
    stripes = np.tile(((np.arange(640) // 20) % 2 * 255).astype(np.uint8), (480, 1))
    frames.append(("stripes", stripes))
    return frames


def time_ms(fn, *args, **kwargs) -> tuple[float, Any]:
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return (time.perf_counter() - start) * 1e3, out


def bouguet_figures(data: Path) -> dict[str, float]:
    """fx, fy relative error and cx, cy error against Bouguet's published result."""
    views = []
    for path in sorted((data / "calib" / "bouguet").glob("Image*.tif")):
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        detection = detect_board(gray, ChessboardSpec(13, 12, 0.030), timeout_ms=2000)
        if detection is not None:
            views.append(CalibrationView(path.name, detection, (gray.shape[1], gray.shape[0])))
    result = calibrate(views, model="4")
    cam = result.camera
    return {
        "views_detected": len(views),
        "views_used": len(result.per_view_px),
        "rms_px": result.rms_px,
        "fx_rel_err_pct": 100 * abs(cam.fx - BOUGUET_FC[0]) / BOUGUET_FC[0],
        "fy_rel_err_pct": 100 * abs(cam.fy - BOUGUET_FC[1]) / BOUGUET_FC[1],
        "cx_err_px": abs(cam.cx - BOUGUET_CC[0]),
        "cy_err_px": abs(cam.cy - BOUGUET_CC[1]),
    }


def main() -> int:
    data = data_dir()
    samples = data / "calib" / "opencv_samples"
    left = sorted(samples.glob("left[0-9][0-9].jpg"))
    if len(left) != 13:
        print(f"real data not found under {data} (set TROPHA_TEST_DATA)", file=sys.stderr)
        return 1
    out: dict[str, Any] = {}

    tropha_s, opencv_s, result = [], [], None
    for _ in range(REPEATS):
        seconds, result = calibrate_tropha(left)
        tropha_s.append(seconds)
        seconds, opencv_rms = calibrate_opencv(left)
        opencv_s.append(seconds)
    assert result is not None
    exact = calibrate(
        [
            CalibrationView(p.name, d, (640, 480))
            for p in left
            if (
                d := detect_board(
                    cv2.imread(str(p), cv2.IMREAD_GRAYSCALE), SPEC_9X6, timeout_ms=2000
                )
            )
        ],
        reject_outliers=False,
    )
    out["calibrate_13"] = {
        "seconds_median": statistics.median(tropha_s),
        "baseline_opencv_seconds_median": statistics.median(opencv_s),
        "ratio_to_baseline": statistics.median(tropha_s) / statistics.median(opencv_s),
        "target_seconds": TARGET_CALIBRATE_S,
        "rms_px_default": result.rms_px,
        "rejected_default": [r.name for r in result.rejected],
        "rms_px_no_reject": exact.rms_px,
        "rms_diff_to_opencv_ref": abs(exact.rms_px - REF_RMS),
        "K_L1_to_opencv_ref": float(np.abs(exact.camera.camera_matrix - REF_K).sum()),
        "K_L1_to_opencv_ref_default": float(np.abs(result.camera.camera_matrix - REF_K).sum()),
        "baseline_opencv_rms": opencv_rms,
    }

    frames = no_board_frames(data)
    ours, plain = [], []
    for _name, gray in frames:
        ms, found = time_ms(detect_board, gray, SPEC_9X6)
        assert found is None
        ours.append(ms)
        ms, _ = time_ms(cv2.findChessboardCorners, gray, (9, 6))
        plain.append(ms)
    worst = int(np.argmax(ours))
    out["no_board_640x480"] = {
        "frames": len(frames),
        "ms_median": statistics.median(ours),
        "ms_p95": float(np.percentile(ours, 95)),
        "ms_max": max(ours),
        "worst_frame": frames[worst][0],
        "baseline_plain_ms_median": statistics.median(plain),
        "baseline_plain_ms_max": max(plain),
        "target_ms_max": TARGET_NO_BOARD_MS,
    }

    with_board = []
    for path in sorted(samples.glob("*[0-9][0-9].jpg")):
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        ms, found = time_ms(detect_board, gray, SPEC_9X6)
        if found is not None:
            with_board.append(ms)
    out["with_board_640x480"] = {
        "frames_found": len(with_board),
        "ms_median": statistics.median(with_board),
        "ms_max": max(with_board),
    }
    out["bouguet"] = bouguet_figures(data)

    c, n, w, b = (
        out["calibrate_13"],
        out["no_board_640x480"],
        out["with_board_640x480"],
        out["bouguet"],
    )
    print(f"{'figure':<48} {'measured':>12} {'baseline':>12} {'target':>10}")
    print(
        f"{'calibrate 13 OpenCV images (s, median of 3)':<48} {c['seconds_median']:>12.2f} {c['baseline_opencv_seconds_median']:>12.2f} {'< 10':>10}"
    )
    print(f"{'  ratio to OpenCV procedure':<48} {c['ratio_to_baseline']:>12.2f}")
    print(
        f"{'  RMS |diff| to OpenCV 0.196335 (px)':<48} {c['rms_diff_to_opencv_ref']:>12.4f} {'':>12} {'< 0.01':>10}"
    )
    print(
        f"{'  K L1 to OpenCV reference':<48} {c['K_L1_to_opencv_ref']:>12.3f} {'':>12} {'< 10':>10}"
    )
    print(
        f"{'no-board frame, worst (ms)':<48} {n['ms_max']:>12.1f} {n['baseline_plain_ms_max']:>12.1f} {'< 100':>10}"
    )
    print(
        f"{'no-board frame, median (ms)':<48} {n['ms_median']:>12.1f} {n['baseline_plain_ms_median']:>12.1f}"
    )
    print(f"{'  worst frame':<48} {n['worst_frame']:>12}")
    print(f"{'board frame, median (ms)':<48} {w['ms_median']:>12.1f}")
    print(
        f"{'Bouguet fx / fy error (%)':<48} {b['fx_rel_err_pct']:>5.3f} / {b['fy_rel_err_pct']:.3f} {'':>12} {'< 0.5':>10}"
    )
    print(
        f"{'Bouguet cx / cy error (px)':<48} {b['cx_err_px']:>5.2f} / {b['cy_err_px']:.2f} {'':>12} {'< 3':>10}"
    )
    target = ROOT / "bench-out" / "calibrate.json"
    target.parent.mkdir(exist_ok=True)
    target.write_text(json.dumps(out, indent=2))
    print(f"wrote {target.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
