"""Bank figures on COIL-100: accuracy, viewpoint error and query time against the per-image baseline.

The protocol (issue: unseen-view evaluation): bank 0:360:45 of objects 2..50 (390 images); queries
every view at 5-degree steps that is not a bank image (3108); tracking fuses the views 45 degrees
on as the docking procedure does (up to a full turn; DoB 1.8 after at least two images). The
settings were tuned on objects 2..25; the figures are reported for 26..50 and for all.
Measured side by side in one process, on one core (OpenCV threads = 1):
- tropha: RootSIFT, one FLANN index over the bank, votes, USAC (RANSAC with local optimisation) on
  the shortlist, the continuous viewpoint (tropha_cli/estimate/viewpoint.py);
- baseline: SIFT as OpenCV ships it, each query matched against every bank image with FLANN
  (each image's index built once, outside the timing: the paper's method as one would run it
  on a fixed bank), Lowe's ratio 0.7 and RANSAC 5 px (SIFT for SURF), likelihood = inliers + 1;
  with tropha's features verifying every image too; both on a sample of the queries (every
  ``--speed-sample``-th), against tropha on the same sample; the speed ratio from the two timed
  in turns on the same blocks of sample queries (``paired_speed``);
- scaling: the same sample on a bank 8x larger (COIL plus rendered synthetic robots);
- build and load time of the 390-image bank.

    python benchmarks/bench_bank.py [--speed-sample N]   # default 8: 389 of the 3108 queries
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
from tropha_cli.bank.evaluate import (  # noqa: E402
    EvalConfig,
    LabelledImage,
    evaluate,
    split_bank_images,
    summarise,
)
from tropha_cli.bank.features import DetectorConfig  # noqa: E402
from tropha_cli.bank.model import Bank, RobotInfo  # noqa: E402
from tropha_cli.bank.scoring import BankMatcher  # noqa: E402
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


TUNED_ON = range(2, 26)  # objects whose figures chose the settings
REPORTED_ON = range(26, 51)


def run_eval(bank: Bank, queries: list[LabelledImage], **kw) -> tuple[dict, list]:
    outcomes = evaluate(bank, queries, EvalConfig(**kw), clock=time.perf_counter)
    return summarise(outcomes, len(bank.entries)), outcomes


def by_objects(bank: Bank, outcomes: list, objects: range, excluded: int) -> dict:
    """The figures of the queries of COIL objects in ``objects`` (robot names are the numbers)."""
    part = [o for o in outcomes if int(o.robot_true) in objects]
    return summarise(part, len(bank.entries), excluded)


PAIRED_BLOCK = 16  # sample queries timed per method before the other takes its turn


def paired_speed(
    fast_bank: Bank, base_bank: Bank, queries: list[LabelledImage], block: int = PAIRED_BLOCK
) -> dict:
    """Query time of tropha and of the baseline, timed in turns on the same blocks of queries.

    Timed in separate passes minutes apart, a busy spell on a shared machine moved the ratio from
    21x to 14x. Timed back to back on each query, tropha ran in the baseline's wake: its 390
    per-image FLANN builds evict tropha's index from the caches (on 160 sample queries tropha's
    median was 12.7 ms between baseline queries, 10.2-11.2 ms with its queries back to back,
    two passes). So each method answers a block of
    ``block`` queries in a row (as each would in use), the other then the same block (which goes
    first alternates): a busy spell of more than a few seconds still slows both alike.
    """
    fast, base = BankMatcher(fast_bank), BankMatcher(base_bank)
    fast.build_index()
    base.build_image_indices()  # the fair baseline: each image's index built once, untimed
    fast_ms: list[float] = []
    base_ms: list[float] = []
    for start in range(0, len(queries), block):
        chunk = queries[start : start + block]
        runs = [(fast, False, fast_ms), (base, True, base_ms)]
        for matcher, exhaustive, times in runs if (start // block) % 2 == 0 else runs[::-1]:
            for q in chunk:
                t0 = time.perf_counter()
                matcher.score_image(q.image, exhaustive=exhaustive)
                times.append((time.perf_counter() - t0) * 1e3)
    fast_median, base_median = float(np.median(fast_ms)), float(np.median(base_ms))
    return {
        "queries": len(queries),
        "block": block,
        "tropha_ms_median": fast_median,
        "baseline_ms_median": base_median,
        "speedup_median": base_median / fast_median,
        "speedup_per_query_median": float(np.median(np.array(base_ms) / np.array(fast_ms))),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--speed-sample",
        type=int,
        default=8,
        help="time the baselines (and the 8x bank) on every N-th query only",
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

    images = find_images(coil, PATTERN, [float(a) for a in range(0, 360, 5)])
    labelled = [
        LabelledImage(ours.robot_index(im.robot), im.angle_deg, read_image(im.path), str(im.path))
        for im in images
    ]
    queries, bank_images = split_bank_images(ours, labelled, coil)
    print(
        f"{len(queries)} queries ({len(bank_images)} bank images left out); "
        f"bank built in {build_s:.1f} s, loaded in {load_s * 1e3:.0f} ms",
        flush=True,
    )
    _, outcomes = run_eval(ours, queries)
    figures = {
        "all": by_objects(ours, outcomes, range(2, 51), len(bank_images)),
        "objects_26_50": by_objects(ours, outcomes, REPORTED_ON, len(bank_images)),
        "objects_2_25_tuned_on": by_objects(ours, outcomes, TUNED_ON, len(bank_images)),
    }
    for name, fig in figures.items():
        print(f"tropha, {name}: {fig}", flush=True)

    sample = queries[:: args.speed_sample]
    fast, _ = run_eval(ours, sample)
    print(f"tropha, speed sample of {len(sample)}: {fast}", flush=True)
    exhaustive_same_features, _ = run_eval(ours, sample, exhaustive=True)
    print(f"tropha features, every image verified: {exhaustive_same_features}", flush=True)
    baseline, _ = run_eval(baseline_bank, sample, exhaustive=True)
    print(f"baseline: {baseline}", flush=True)

    robots, views = synthetic_views(7 * ours.n_robots + 1)  # 8x the COIL bank's robots in all
    coil_views = [
        ViewImage(
            ours.robots[e.robot].name, ours.angles_deg[e.view], read_image(Path(e.source)), e.source
        )
        for e in ours.entries
    ]
    big = build_bank([*coil_views, *views], [*ours.robots, *robots], BANK_ANGLES, DetectorConfig())
    scaled, _ = run_eval(big, sample)
    small_same, _ = run_eval(ours, sample)
    print(f"8x bank ({len(big.entries)} images): {scaled}", flush=True)

    paired = paired_speed(ours, baseline_bank, sample)
    print(f"paired timing: {paired}", flush=True)
    speedup = paired["speedup_median"]
    growth = scaled["timing"]["query_ms_median"] / small_same["timing"]["query_ms_median"]
    results = {
        "queries": len(queries),
        "excluded_bank_images": len(bank_images),
        "build_s": build_s,
        "load_s": load_s,
        "bank_file_mb": size_mb,
        "tropha": figures,
        "speed_sample": {
            "queries": len(sample),
            "tropha": fast,
            "tropha_exhaustive": exhaustive_same_features,
            "baseline": baseline,
            "paired": paired,
            "speedup_median": speedup,
        },
        "bank_8x": {
            "bank_images": len(big.entries),
            "figures": scaled,
            "same_queries_1x": small_same,
            "median_growth": growth,
        },
    }
    print(f"\n{'figure':<40}{'all':>8}{'26..50':>8}{'2..25':>8}")
    rows = [
        ("single view: type", "single_view", "type_accuracy"),
        ("single view: nearest bank view", "single_view", "view_accuracy"),
        ("single view: view error p95 deg", "single_view", "view_error_deg_p95"),
        ("tracking: type", "tracking", "type_accuracy"),
        ("tracking: type + nearest bank view", "tracking", "accuracy"),
        ("tracking: near-grid (<= 5 deg)", "tracking", "near_grid_accuracy"),
        ("tracking: view error median deg", "tracking", "view_error_deg_median"),
        ("tracking: view error p95 deg", "tracking", "view_error_deg_p95"),
    ]
    for label, part, key in rows:
        print(f"{label:<40}" + "".join(f"{figures[n][part][key]:>8.3f}" for n in figures))
    for label, key in [
        ("tracking, settled: fraction", "fraction"),
        ("tracking, settled: view error p95 deg", "view_error_deg_p95"),
    ]:
        print(
            f"{label:<40}"
            + "".join(f"{figures[n]['tracking']['settled'][key]:>8.3f}" for n in figures)
        )
    print(
        f"median query ms on the sample, timed in turns: tropha {paired['tropha_ms_median']:.1f}, "
        f"baseline {paired['baseline_ms_median']:.1f}: {speedup:.1f}x; "
        f"8x bank median growth: {growth:.2f}x; build {build_s:.1f} s; load {load_s * 1e3:.0f} ms"
    )
    print(f"wrote {write_results('bank', results)}")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
