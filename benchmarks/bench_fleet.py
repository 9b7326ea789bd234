"""A fleet's replay regression, three ways (issue: every log, section 5): logs per second on one
process, on N processes and on a Dask LocalCluster of N workers, with the same per-log answers,
and what the cluster's scheduling costs per log (the cluster's time per log minus the pool's).

python benchmarks/bench_fleet.py [LOGS]   (writes bench-out/fleet.json; default 100 logs)
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

from _common import prepare_world, write_results

from tropha_cli.cli.dock_run import Overrides, _replay_quiet
from tropha_cli.dock.procedure.machine import ProcedureConfig
from tropha_cli.dock.run import trials as sim_trials
from tropha_cli.dock.run.fleet import run_all
from tropha_cli.sim.world import docking_world as world

TIMING = ("replay_s", "speed_x", "decisions_per_s")


def _answers(reports: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in reports]


def main() -> None:
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    jobs = os.cpu_count() or 1
    options = {"bank": None, "refs": {}, "overrides": Overrides(), "exact": False}
    with tempfile.TemporaryDirectory() as tmp:
        folder = prepare_world(Path(tmp) / "world")
        names = tuple(s.name for s in world.RECEIVERS if s.in_bank)
        logs = Path(tmp) / "logs"
        logs.mkdir()
        specs = sim_trials.draw_trials(count, 2027, names)
        sim_trials.run_trials(folder, specs, ProcedureConfig(), jobs, log_dir=logs)
        paths = sorted(logs.iterdir())
        runs = {}
        answers = {}
        for name, kwargs in (
            ("one_process", {"jobs": 1}),
            (f"{jobs}_processes", {"jobs": jobs}),
            (f"local_cluster_{jobs}_workers", {"scheduler": f"local:{jobs}"}),
        ):
            started = time.perf_counter()
            reports = run_all(_replay_quiet, paths, args=(options,), **kwargs)
            wall = time.perf_counter() - started
            answers[name] = _answers(reports)
            runs[name] = {
                "wall_s": wall,
                "logs_per_s": len(paths) / wall,
                "agree": sum(1 for r in reports if r["agrees"]),
            }
            print(f"{name:28s} {len(paths) / wall:7.1f} logs/s ({wall:.1f} s)", flush=True)
    first = next(iter(answers.values()))
    pool, cluster = runs[f"{jobs}_processes"], runs[f"local_cluster_{jobs}_workers"]
    summary = {
        "logs": len(paths),
        "jobs": jobs,
        "runs": runs,
        "same_answers": all(a == first for a in answers.values()),
        # the cluster's start-up included: what a fleet's nightly run pays per log
        "scheduler_cost_ms_per_log": (cluster["wall_s"] - pool["wall_s"]) / len(paths) * 1e3,
    }
    path = write_results("fleet", summary)
    print(f"same answers everywhere: {summary['same_answers']}; scheduler cost "
          f"{summary['scheduler_cost_ms_per_log']:.1f} ms per log; {path}")  # fmt: skip
    if not summary["same_answers"]:
        sys.exit(1)


if __name__ == "__main__":
    main()
