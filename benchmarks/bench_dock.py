"""The docking procedure's figures (issue: docking procedure, section 8), in one run.

- 200 seeded trials in the simulated world (a random receiver among the 4 types, start
  0.5-1.5 m at any bearing) on all cores: success, recognition of accepted estimates, the TRUE
  final coil misalignment (p95), the charging current of every success against the pair's
  peak, median moves and simulated time, wall time.
- Every trial's MCAP log replayed with --check's comparison: all must agree; replay speed
  against each log's own time span, decisions per second; the logs' size per minute of run.

python benchmarks/bench_dock.py [TRIALS]   (writes bench-out/dock.json)
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from _common import prepare_world, write_results

from tropha_cli.dock.procedure.machine import ProcedureConfig
from tropha_cli.dock.run import trials as sim_trials
from tropha_cli.sim.world import docking_world as world


def _replay(path: str) -> dict:
    from tropha_cli.cli.dock_run import replay_one

    return replay_one(Path(path), bank=None, refs={})


def main() -> None:
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    jobs = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        folder = prepare_world(Path(tmp) / "world")
        names = tuple(s.name for s in world.RECEIVERS if s.in_bank)
        specs = sim_trials.draw_trials(count, 2026, names)
        logs = Path(tmp) / "logs"
        logs.mkdir()
        started = time.perf_counter()
        results = sim_trials.run_trials(folder, specs, ProcedureConfig(), jobs, log_dir=logs)
        wall = time.perf_counter() - started
        summary = sim_trials.summarise(results, wall)
        docked = [r for r in results if r.docked]
        peak = world.CHARGER.current_limit_a
        summary["current_at_90pct_of_peak_in_every_success"] = all(
            r.current_a >= 0.9 * peak for r in docked
        )
        summary["failed_trials"] = [r.to_json() for r in results if not r.docked]
        paths = sorted(str(p) for p in logs.iterdir())
        started = time.perf_counter()
        with ProcessPoolExecutor(jobs) as pool:
            replays = list(pool.map(_replay, paths))
        replay_wall = time.perf_counter() - started
        sizes = np.array([Path(p).stat().st_size for p in paths], dtype=float)
        spans = np.array([r["log_span_s"] for r in replays])
        summary["replay"] = {
            "logs": len(replays),
            "agree": sum(1 for r in replays if r["agrees"]),
            "wall_s": replay_wall,
            "speed_x_median": float(np.median([r["speed_x"] for r in replays])),
            "speed_x_min": float(np.min([r["speed_x"] for r in replays])),
            "decisions_per_s_median": float(np.median([r["decisions_per_s"] for r in replays])),
            "decisions_per_s_min": float(np.min([r["decisions_per_s"] for r in replays])),
        }
        summary["log_mb_median"] = float(np.median(sizes) / 1e6)
        summary["log_mb_per_min_median"] = float(np.median(sizes / 1e6 / (spans / 60.0)))
        summary["jobs"] = jobs
    path = write_results("dock", summary)
    fm = summary["final_misalignment"]
    print(
        f"{count} trials in {wall:.0f} s on {jobs} processes: success {summary['success_rate']:.1%}, "
        f"recognition {summary['recognition_accuracy']:.1%}, p95 {fm['lateral_mm_p95']:.2f} mm / "
        f"{fm['yaw_deg_p95']:.2f} deg, min current {summary['charging_current_a_min']:.3f} A, "
        f"moves {summary['moves_median']:g}, sim time {summary['sim_time_s_median']:.0f} s"
    )
    rp = summary["replay"]
    print(
        f"replay: {rp['agree']} of {rp['logs']} agree; {rp['speed_x_min']:.0f}x the log's span "
        f"(min), {rp['decisions_per_s_min']:.0f} decisions/s (min); "
        f"log {summary['log_mb_median']:.1f} MB, {summary['log_mb_per_min_median']:.1f} MB/min"
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
