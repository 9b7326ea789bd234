"""Live docking in the loop (issue: live docking, section 7): 50 seeded trials.

Every part over its real protocol: the Create 2 driver against the Open Interface simulator on
a pty, the rendered camera, the charger driver against the charger node over SLCAN on a pty.
Each trial draws a receiver type, a start distance of 0.5-1.5 m and a viewpoint from its seed.

python benchmarks/bench_live.py [TRIALS]   (writes bench-out/live.json)
"""

from __future__ import annotations

import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import ROOT, write_results

from tropha_cli.cli import main as tropha
from tropha_cli.dock.procedure.machine import ProcedureConfig
from tropha_cli.dock.run import live
from tropha_cli.dock.run import trials as sim_trials
from tropha_cli.dock.run.profile import load_transmitter_profile


def main() -> None:
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        try:
            tropha(["sim", "prepare", str(folder / "world")])
        except SystemExit as done:
            assert not done.code
        shutil.copy(ROOT / "rigs" / "tropha_charger.dbc", folder)
        text = (ROOT / "rigs" / "transmitter-sim.toml").read_text()
        (folder / "p.toml").write_text(text.replace("../out/demo/world", str(folder / "world")))
        started = time.perf_counter()
        for i in range(count):
            rng = np.random.default_rng([2026, i])
            receiver = ("R1", "R2", "R3", "R4")[int(rng.integers(0, 4))]
            settings = (
                f"sim.receiver={receiver}",
                f"sim.seed={i}",
                f"sim.start_distance_m={rng.uniform(0.5, 1.5):.3f}",
                f"sim.start_view_deg={rng.uniform(0, 360):.1f}",
            )
            profile = load_transmitter_profile(folder / "p.toml", settings)
            r = live.dock_live(profile, ProcedureConfig()).without_world()
            results.append(r)
            lateral_mm = math.nan if r.misalignment is None else r.misalignment.lateral_m * 1000
            print(
                f"{i:3d} {receiver} {r.code:18s} {lateral_mm:+6.2f} mm",
                flush=True,
            )
        wall = time.perf_counter() - started
    summary = sim_trials.summarise(results, wall)
    summary["failed_trials"] = [r.to_json() for r in results if not r.docked]
    path = write_results("live", summary)
    fm = summary["final_misalignment"]
    print(
        f"{count} live trials in the loop in {wall:.0f} s: success {summary['success_rate']:.1%}, "
        f"recognition {summary['recognition_accuracy']:.1%}, p95 {fm['lateral_mm_p95']:.2f} mm / "
        f"{fm['yaw_deg_p95']:.2f} deg; wrote {path}"
    )


if __name__ == "__main__":
    main()
