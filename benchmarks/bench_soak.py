"""The soak that proves nothing is lost (issue: dock where the current is, section 4): 1000
simulated trials with a real robot's errors drawn at random and each fault kind in 10 % of
them; every trial leaves a complete log, every log replays with the decisions compared, every
failure carries its Nav2 code (dock/run/soak.py; 50 of them run in CI, tests/dock/test_soak.py).

python benchmarks/bench_soak.py [TRIALS]   (writes bench-out/soak.json; default 1000; a log that
                                            does not replay is kept in bench-out/soak-disagree/)
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from _common import prepare_world, write_results

from tropha_cli.dock.run.soak import run_soak


def main() -> None:
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    jobs = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        folder = prepare_world(Path(tmp) / "world")
        logs = Path(tmp) / "logs"
        logs.mkdir()
        started = time.perf_counter()
        report = run_soak(folder, count, 2026, logs, jobs)
        report["wall_s"] = time.perf_counter() - started
        kept = Path(__file__).resolve().parents[1] / "bench-out" / "soak-disagree"
        for row in report["disagree"]:  # keep the evidence: the temporary folder goes
            kept.mkdir(parents=True, exist_ok=True)
            shutil.copy(row["log"], kept)
            row["log"] = str(kept / Path(row["log"]).name)
    path = write_results("soak", report)
    print(f"{report['finished']} of {count} trials finished, {report['logs']} logs, "
          f"{report['logs_replay_and_agree']} replay and agree; failures without a Nav2 code: "
          f"{len(report['failures_without_a_nav2_code'])}; by fault: {report['by_fault']}; {path}")  # fmt: skip
    lost = (
        report["finished"] != count
        or report["logs"] != count
        or report["logs_replay_and_agree"] != count
        or report["failures_without_a_nav2_code"]
    )
    sys.exit(1 if lost else 0)


if __name__ == "__main__":
    main()
