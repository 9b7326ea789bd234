"""Bank figures on COIL-100: accuracy and query time against the paper's per-image baseline.

Measured side by side in one process, on one core (OpenCV threads = 1):
- baseline: SIFT as OpenCV ships it, each query matched against every bank image with FLANN,
  Lowe's ratio 0.7 and RANSAC 5 px (the paper's method with SIFT for SURF), likelihood = inliers + 1;
- tropha: RootSIFT, one FLANN index over the bank, votes, RANSAC on the shortlist;
- scaling: the same queries on a bank 8x larger (COIL plus rendered synthetic robots);
- build and load time of the 390-image bank.

    python benchmarks/bench_bank.py [--sample N]   # queries of every N-th robot (default 1 = all 1166)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import shared_data, write_results  # noqa: E402

from tropha_cli.bank.build import ViewImage, build_bank  # noqa: E402
from tropha_cli.bank.evaluate import EvalConfig, LabelledImage, evaluate, summarise  # noqa: E402
from tropha_cli.bank.features import DetectorConfig  # noqa: E402
from tropha_cli.bank.model import Bank, RobotInfo  # noqa: E402
from tropha_cli.bank.source import find_images, load_robots_file, read_image  # noqa: E402
from tropha_cli.bank.store import load_bank, save_bank  # noqa: E402

PATTERN = "obj{robot}__{angle}.png"
BANK_ANGLES = [float(a) for a in range(0, 360, 45)]
# The paper's method with SIFT in place of SURF: OpenCV's default SIFT, plain descriptors.
BASELINE_DETECTOR = DetectorConfig(name="sift", contrast_threshold=0.04, rootsift=False)


def coil_bank(coil: Path, detector: DetectorConfig, min_features: int = 5) -> Bank:
    images = find_images(coil, PATTERN, BANK_ANGLES)
    robots = load_robots_file(coil, list(dict.fromkeys(im.robot for im in images)))
    views = [ViewImage(im.robot, im.angle_deg, read_image(im.path), str(im.path)) for im in images]
    return build_bank(views, robots, BANK_ANGLES, detector, min_features=min_features)


def synthetic_views(n_robots: int, size_px: int = 128) -> tuple[list[RobotInfo], list[ViewImage]]:
    """Rendered robots at the bank viewpoints, framed like COIL objects (128 px, black backdrop)."""
    from tropha_cli.sim.world.render import render_view
    from tropha_cli.sim.world.robots import RobotModel
    from tropha_cli.vision.camera import CameraModel

    camera = CameraModel.from_fov(size_px, size_px, focal_px=size_px * 1.3)
    robots, views = [], []
    for i in range(n_robots):
        robot = RobotModel.procedural(f"S{i}", seed=1000 + i, symmetric=i % 5 == 0)
        robots.append(RobotInfo(robot.name))
        for angle in BANK_ANGLES:
            image, _ = render_view(robot, angle, camera, seed=i, background_seed=i)
            views.append(ViewImage(robot.name, angle, image, f"synthetic {robot.name}/{angle:g}"))
    return robots, views


def run_eval(bank: Bank, queries: list[LabelledImage], **kw) -> dict:
    outcomes = evaluate(bank, queries, EvalConfig(**kw), clock=time.perf_counter)
    return summarise(outcomes, len(bank.entries))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--sample", type=int, default=1, help="query the images of every N-th robot only"
    )
    args = parser.parse_args()
    cv2.setNumThreads(1)
    coil = shared_data() / "coil-100"
    if not coil.is_dir():
        sys.exit(f"COIL-100 not found at {coil} (set TROPHA_TEST_DATA)")

    t0 = time.perf_counter()
    ours = coil_bank(coil, DetectorConfig())
    build_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "coil.bank"
        save_bank(ours, path)
        t0 = time.perf_counter()
        load_bank(path)
        load_s = time.perf_counter() - t0
        size_mb = path.stat().st_size / 1e6
    # OpenCV's default SIFT finds as few as 3 features on some COIL views: keep them all, as the
    # paper's method would (they simply score low).
    baseline_bank = coil_bank(coil, BASELINE_DETECTOR, min_features=0)

    # Sample whole robots, so that every query keeps the images tracking moves on to.
    sampled = {r.name for r in ours.robots[:: args.sample]}
    images = find_images(coil, PATTERN, [float(a) for a in range(0, 360, 15)])
    queries = [
        LabelledImage(ours.robot_index(im.robot), im.angle_deg, read_image(im.path), str(im.path))
        for im in images
        if im.robot in sampled
    ]
    print(
        f"{len(queries)} queries; bank built in {build_s:.1f} s, loaded in {load_s * 1e3:.0f} ms",
        flush=True,
    )
    fast = run_eval(ours, queries)
    print(f"tropha: {fast}", flush=True)
    exhaustive_same_features = run_eval(ours, queries, exhaustive=True)
    print(f"tropha features, every image verified: {exhaustive_same_features}", flush=True)
    baseline = run_eval(baseline_bank, queries, exhaustive=True)
    print(f"baseline: {baseline}", flush=True)

    robots, views = synthetic_views(7 * ours.n_robots + 1)  # 8x the COIL bank's robots in all
    coil_views = [
        ViewImage(
            ours.robots[e.robot].name, ours.angles_deg[e.view], read_image(Path(e.source)), e.source
        )
        for e in ours.entries
    ]
    big = build_bank([*coil_views, *views], [*ours.robots, *robots], BANK_ANGLES, DetectorConfig())
    scaled = run_eval(big, queries)
    small_same = run_eval(ours, queries)
    print(f"8x bank ({len(big.entries)} images): {scaled}", flush=True)

    speedup = baseline["timing"]["query_ms_median"] / fast["timing"]["query_ms_median"]
    growth = scaled["timing"]["query_ms_median"] / small_same["timing"]["query_ms_median"]
    results = {
        "queries": len(queries),
        "build_s": build_s,
        "load_s": load_s,
        "bank_file_mb": size_mb,
        "tropha": fast,
        "tropha_exhaustive": exhaustive_same_features,
        "baseline": baseline,
        "speedup_median": speedup,
        "bank_8x": {
            "bank_images": len(big.entries),
            "figures": scaled,
            "same_queries_1x": small_same,
            "median_growth": growth,
        },
    }
    print(f"\n{'figure':<34}{'tropha':>10}{'baseline':>10}")
    for key, label in [
        ("type_accuracy", "single view: type"),
        ("view_accuracy", "single view: type+view"),
    ]:
        print(f"{label:<34}{fast['single_view'][key]:>10.3f}{baseline['single_view'][key]:>10.3f}")
    for key, label in [("accuracy", "tracking"), ("on_grid_accuracy", "tracking on bank views")]:
        print(f"{label:<34}{fast['tracking'][key]:>10.3f}{baseline['tracking'][key]:>10.3f}")
    print(
        f"{'median query ms':<34}{fast['timing']['query_ms_median']:>10.1f}{baseline['timing']['query_ms_median']:>10.1f}"
    )
    print(
        f"speed-up of the median: {speedup:.1f}x; 8x bank median growth: {growth:.2f}x; "
        f"build {build_s:.1f} s; load {load_s * 1e3:.0f} ms"
    )
    print(f"wrote {write_results('bank', results)}")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
