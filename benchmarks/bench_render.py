"""Renderer speed: median frames/s at 640x480 on one core, robot with a marker, lens distortion.

Run ``python benchmarks/bench_render.py``; prints a table and writes bench-out/render.json.
The viewpoint sweeps once around the robot so every side (and the marker) is drawn. Target
(issue 2, section 2): at least 30 frames/s. The reference row is the same scene without
distortion, blur or noise, so the ratios show what each stage costs.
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

from tropha_cli.sim.world.render import Marker, RobotModel, Scene, camera_pose_for_view, render  # noqa: E402
from tropha_cli.vision.camera import CameraModel  # noqa: E402

TARGET_FPS = 30.0  # issue 2, section 2
FRAMES = 120
WARMUP = 5
# A typical webcam's barrel distortion (k1, k2, p1, p2, k3).
DIST = (-0.28, 0.09, 0.0012, -0.0008, -0.01)


def scene_with_marker() -> Scene:
    """One textured robot carrying a 7 x 6 chessboard on its right side, on the floor."""
    robot = RobotModel.procedural("bench", 6)
    index, clear_h = robot.sides["right"]
    width_m = float(robot.faces[index].polygon_st_m[:, 0].max())
    marker = Marker.chessboard(7, 6, 0.85 * min(width_m / 10, clear_h / 9))
    robot = robot.with_marker(marker, robot.board_pose(marker, "right"))
    return Scene([(robot, np.eye(4))])


def time_frames(
    scene: Scene, camera: CameraModel, blur_px: float = 0.0, noise_sigma: float = 0.0
) -> tuple[list[float], list[float]]:
    """Wall and CPU seconds per frame over a sweep around the robot (after a warm-up)."""
    poses = [camera_pose_for_view(360.0 * i / FRAMES, 0.9) for i in range(FRAMES)]
    for pose in poses[:WARMUP]:
        render(scene, camera, pose, blur_px=blur_px, noise_sigma=noise_sigma)
    wall, cpu = [], []
    for i, pose in enumerate(poses):
        start, start_cpu = time.perf_counter(), time.process_time()
        render(scene, camera, pose, blur_px=blur_px, noise_sigma=noise_sigma, seed=i)
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return wall, cpu


def main() -> int:
    # The target is per core: one OpenCV thread, and CPU time (on a shared machine, wall time
    # also counts the time other processes hold the core).
    cv2.setNumThreads(1)
    scene = scene_with_marker()
    pinhole = CameraModel.from_fov(640, 480, 520.0)
    distorted = CameraModel.from_fov(640, 480, 520.0, dist_coeffs=DIST)
    cases: list[tuple[str, CameraModel, dict[str, float]]] = [
        ("pinhole, clean (reference)", pinhole, {}),
        ("distortion (target case)", distorted, {}),
        ("distortion + blur 1 px + noise 3", distorted, {"blur_px": 1.0, "noise_sigma": 3.0}),
    ]
    rows: list[dict[str, Any]] = []
    for name, camera, kwargs in cases:
        wall, cpu = time_frames(scene, camera, **kwargs)
        rows.append(
            {
                "case": name,
                "fps_median": 1.0 / statistics.median(cpu),
                "ms_median": 1e3 * statistics.median(cpu),
                "ms_p95": 1e3 * float(np.percentile(cpu, 95)),
                "wall_fps_median": 1.0 / statistics.median(wall),
            }
        )
    reference = rows[0]["ms_median"]
    print(f"renderer, 640x480, one OpenCV thread, {FRAMES} frames per case, CPU time per frame")
    print(f"{'case':36s} {'fps':>7s} {'ms med':>7s} {'ms p95':>7s} {'x ref':>6s} {'wall fps':>9s}")
    for row in rows:
        row["time_vs_reference"] = row["ms_median"] / reference
        print(
            f"{row['case']:36s} {row['fps_median']:7.1f} {row['ms_median']:7.2f} {row['ms_p95']:7.2f} "
            f"{row['time_vs_reference']:6.2f} {row['wall_fps_median']:9.1f}"
        )
    target = float(rows[1]["fps_median"])
    print(
        f"target case: {target:.1f} frames/s vs target {TARGET_FPS:.0f} ({target / TARGET_FPS:.1f}x)"
    )
    result = {
        "area": "render",
        "image_size": [640, 480],
        "threads": 1,
        "clock": "process CPU time",
        "frames": FRAMES,
        "target_fps": TARGET_FPS,
        "fps_median": target,
        "meets_target": target >= TARGET_FPS,
        "cases": rows,
    }
    out = write_results("render", result)
    print(f"wrote {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
