"""Marker pose speed: per 640x480 frame with a marker (median) and without one (worst case).

Run ``python benchmarks/bench_marker.py``; prints a table and writes bench-out/marker.json.
Frames are rendered in the docking scene of ``tropha_cli.sim.world.dock_scene`` (lens distortion, blur
0.8 px, noise 2 grey levels) from random robot poses up to 400 mm / 45 deg from a docking pose
0.5 m from the board, plus frames without a marker: the same scene without the board, and
random-texture images. Targets (issue 3,
section 4): median under 15 ms with a marker, worst case under 100 ms without one, one core.
Each tropha row also counts the frames whose search was cut short by the 80 ms frame budget
(``timed_out``: reported as such, not as "no marker").
Baseline, measured in the same run on the same frames: OpenCV's textbook pipeline
(findChessboardCorners with its default flags, cornerSubPix, solvePnP iterative).
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _common import write_results  # noqa: E402

from tropha_cli.sim.world.dock_scene import (  # noqa: E402
    CAMERA,
    docking_scene,
    random_start,
    render_dock_view,
)
from tropha_cli.vision.boards import ChessboardSpec  # noqa: E402
from tropha_cli.vision.marker import estimate_marker_pose  # noqa: E402

TARGET_MEDIAN_MS = 15.0  # issue 3, section 4
TARGET_NO_MARKER_MAX_MS = 100.0  # issue 3, section 4
FRAMES = 80
NO_MARKER_FRAMES = 40
REPEATS = 3  # each frame is timed this many times; the median of the repeats counts
# The baseline's corner refinement: OpenCV's calibration sample values.
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)


def frames(spec: ChessboardSpec, count: int, with_marker: bool, seed: int) -> list[np.ndarray]:
    """Grey frames from random robot poses near the dock (the marker fully in view if present)."""
    scene = docking_scene(spec, with_marker=with_marker)
    rng = np.random.default_rng(seed)
    out: list[np.ndarray] = []
    while len(out) < count:
        image, truth = render_dock_view(scene, random_start(rng), seed=len(out))
        if with_marker and not truth.markers[0].visible:
            continue
        out.append(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
    return out


def texture_frames(count: int, seed: int) -> list[np.ndarray]:
    """Random textures at several scales: the frames that keep a chessboard search busy."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        noise = rng.integers(0, 256, (480, 640), dtype=np.uint8)
        out.append(cv2.GaussianBlur(noise, (0, 0), 0.5 + 3.0 * (i % 4) / 3))
    return out


def baseline_pose(gray: np.ndarray, spec: ChessboardSpec) -> bool:
    """OpenCV's textbook chessboard pose: default flags, no time bound."""
    found, corners = cv2.findChessboardCorners(gray, spec.pattern_size)
    if not found:
        return False
    corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), SUBPIX_CRITERIA)
    ok, _rvec, _tvec = cv2.solvePnP(
        spec.object_points_m, corners, CAMERA.camera_matrix, CAMERA.dist_coeffs
    )
    return bool(ok)


def time_each(fn: Any, images: list[np.ndarray]) -> tuple[list[float], int]:
    """Milliseconds per image (median of REPEATS) and how many images gave a pose."""
    times, found = [], 0
    for gray in images:
        runs = []
        for _ in range(REPEATS):
            start = time.perf_counter()
            result = fn(gray)
            runs.append((time.perf_counter() - start) * 1e3)
        times.append(statistics.median(runs))
        found += bool(result)
    return times, found


def summary(name: str, times: list[float], found: int) -> dict[str, Any]:
    return {
        "case": name,
        "frames": len(times),
        "found": found,
        "ms_median": statistics.median(times),
        "ms_p95": float(np.percentile(times, 95)),
        "ms_max": max(times),
    }


def main() -> int:
    cv2.setNumThreads(1)  # the targets are per core
    rows: list[dict[str, Any]] = []
    for spec in (ChessboardSpec(7, 6, 0.020), ChessboardSpec(7, 6, 0.030)):
        label = f"7x6:{spec.square_m * 1000:g}"
        with_marker = frames(spec, FRAMES, True, seed=1)
        without = frames(spec, NO_MARKER_FRAMES // 2, False, seed=2) + texture_frames(
            NO_MARKER_FRAMES // 2, seed=3
        )

        def tropha(gray: np.ndarray, spec: ChessboardSpec = spec) -> bool:
            return estimate_marker_pose(gray, spec, CAMERA).found

        def baseline(gray: np.ndarray, spec: ChessboardSpec = spec) -> bool:
            return baseline_pose(gray, spec)

        for name, fn in (("tropha", tropha), ("opencv baseline", baseline)):
            for case, images in (("marker", with_marker), ("no marker", without)):
                row = {"board": label, **summary(f"{name}, {case}", *time_each(fn, images))}
                if name == "tropha":
                    row["timed_out"] = sum(
                        estimate_marker_pose(gray, spec, CAMERA).timed_out for gray in images
                    )
                rows.append(row)

    print(f"marker pose, 640x480, one OpenCV thread, {REPEATS} timings per frame")
    print(
        f"{'board':8s} {'case':28s} {'found':>9s} {'ms med':>7s} {'ms p95':>7s} {'ms max':>7s} {'x base':>7s} {'cut short':>9s}"
    )
    for row in rows:
        base = next(
            r for r in rows
            if r["board"] == row["board"] and r["case"] == row["case"].replace("tropha", "opencv baseline")
        )  # fmt: skip
        row["median_vs_baseline"] = row["ms_median"] / base["ms_median"]
        row["max_vs_baseline"] = row["ms_max"] / base["ms_max"]
        print(
            f"{row['board']:8s} {row['case']:28s} {row['found']:4d}/{row['frames']:<4d} "
            f"{row['ms_median']:7.2f} {row['ms_p95']:7.2f} {row['ms_max']:7.2f} {row['median_vs_baseline']:7.2f} "
            f"{row.get('timed_out', '-')!s:>9s}"
        )
    main_rows = [r for r in rows if r["board"] == "7x6:20" and r["case"].startswith("tropha")]
    median_ms = main_rows[0]["ms_median"]
    no_marker_max_ms = main_rows[1]["ms_max"]
    print(
        f"7x6:20: median {median_ms:.2f} ms with a marker (target < {TARGET_MEDIAN_MS:g}), "
        f"worst {no_marker_max_ms:.2f} ms without (target < {TARGET_NO_MARKER_MAX_MS:g})"
    )
    result = {
        "area": "marker",
        "image_size": [640, 480],
        "threads": 1,
        "target_median_ms": TARGET_MEDIAN_MS,
        "target_no_marker_max_ms": TARGET_NO_MARKER_MAX_MS,
        "median_ms": median_ms,
        "no_marker_max_ms": no_marker_max_ms,
        "meets_targets": median_ms < TARGET_MEDIAN_MS
        and no_marker_max_ms < TARGET_NO_MARKER_MAX_MS,
        "cases": rows,
    }
    out = write_results("marker", result)
    print(f"wrote {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
