"""Rig speed figures against the built-in simulator (issue 4, section 7).

Run ``python benchmarks/bench_rig.py [--quick]``; prints a table and writes bench-out/rig.json.

1. Software overhead per point (everything but commanded motion and settle time), median;
   target < 10 ms. Measured on a sweep with zero settle, one sample per point from a charger
   sending every 1 ms, raw samples written to MCAP as the CLI does, and simulated motion
   10 000x faster than real time; the simulated motion time (scaled to real time) is
   subtracted, and the simulator's coil physics is evaluated for all grid poses beforehand (it
   is not the driver's overhead). Baseline in the same run: one bare status query
   ('?' -> '<...>') on the same pty, the smallest exchange a point can cost.
2. The charger listener at 2000 frames/s for 60 s (``--quick``: 3 s) on python-can's virtual bus
   and over the SLCAN pty: frames sent, received, lost (rolling counter gaps); target: none lost.
3. ``tropha rig sweep --rig rigs/sim.toml --lateral -20:20:1 --yaw -30:30:5 --settle-ms 0``
   (41 x 13 points, 5 samples each, the profile's fast motion: 20x real time), wall time of the
   whole command; target < 60 s. Baseline: the time the charger needs to send the samples alone
   (533 x 5 frames x 10 ms). Then ``tropha rig report`` draws docs/rig_report.png from it.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _common import write_results  # noqa: E402

from tropha_cli.logs.rig_samples import SampleLog, samples_path  # noqa: E402
from tropha_cli.rig.plan import serpentine  # noqa: E402
from tropha_cli.rig.profile import load_profile  # noqa: E402
from tropha_cli.rig.results import ResultsWriter, grid_text  # noqa: E402
from tropha_cli.rig.session import open_rig  # noqa: E402
from tropha_cli.rig.sweep import run_sweep  # noqa: E402

TARGET_OVERHEAD_MS = 10.0  # issue 4, section 7
TARGET_FRAMES_PER_S = 2000  # issue 4, section 7
TARGET_SWEEP_S = 60.0  # issue 4, section 7
PROFILE = load_profile(ROOT / "rigs" / "sim.toml")
FRAME_PERIOD_S = 0.010  # CHG_Status cycle time in rigs/tropha_charger.dbc


def overhead() -> dict[str, float]:
    """Per-point time of a sweep whose motion and settle take (almost) no time."""
    sim = replace(PROFILE.sim, time_scale=10_000.0, frame_period_ms=1.0)
    profile = replace(PROFILE, sim=sim)
    lat, yaw, gap = [float(x) for x in range(-20, 21)], [-10.0, 0.0, 10.0], [5.0]
    points = serpentine(lat, yaw, gap)
    with tempfile.TemporaryDirectory() as tmp, open_rig(profile) as rig:
        grbl = rig.sim.grbl
        rig.sim.warm(points)  # the simulator's physics is not the driver's overhead
        header = {"grid": grid_text(lat, yaw, gap), "samples": "1"}
        with (
            ResultsWriter(Path(tmp), header, False, "t") as w,
            SampleLog(samples_path(Path(tmp), w.session)) as raw,
        ):
            moving0 = grbl.moving_s
            out = run_sweep(rig.stage, rig.charger, list(enumerate(points)), w, raw, 1, 0.0)
            motion_real_s = (grbl.moving_s - moving0) / sim.time_scale
        queries = []
        for _ in range(200):
            t0 = time.perf_counter()
            rig.stage.status()
            queries.append(time.perf_counter() - t0)
    totals = [t.total_s for t in out.timings]
    per_point_motion_s = motion_real_s / len(totals)
    overheads = [t - per_point_motion_s for t in totals]
    return {
        "points": len(totals),
        "overhead_ms_median": statistics.median(overheads) * 1000,
        "overhead_ms_p90": sorted(overheads)[int(0.9 * len(overheads))] * 1000,
        "move_ms_median": statistics.median(t.move_s for t in out.timings) * 1000,
        "sample_ms_median": statistics.median(t.sample_s for t in out.timings) * 1000,
        "record_ms_median": statistics.median(t.record_s for t in out.timings) * 1000,
        "motion_ms_per_point": per_point_motion_s * 1000,
        "baseline_status_query_ms_median": statistics.median(queries) * 1000,
    }


def keep_up(transport: str, seconds: float) -> dict[str, float]:
    """Frames sent, received and lost with the node sending every 0.5 ms."""
    from tropha_cli.hw.charger import open_charger
    from tropha_cli.sim.rig.rig import SimulatedRig

    profile = replace(
        PROFILE, sim=replace(PROFILE.sim, frame_period_ms=1000.0 / TARGET_FRAMES_PER_S)
    )
    with SimulatedRig(profile, stage=False, charger=True, charger_transport=transport) as sim:
        cfg = replace(profile.charger, interface=transport)
        with open_charger(cfg, sim.can_channel, sim.can_options) as charger:
            charger.read()
            sent0, got0, lost0 = sim.node.sent, charger.listener.count, charger.listener.lost_frames
            t0 = time.perf_counter()
            time.sleep(seconds)
            sent = sim.node.sent - sent0
            elapsed = time.perf_counter() - t0
            time.sleep(0.3)  # frames in flight
            got = charger.listener.count - got0
            lost = charger.listener.lost_frames - lost0
            dropped = sim.node.dropped
    return {"seconds": round(elapsed, 2), "sent": sent, "received": got, "lost": lost,
            "frames_per_s": round(sent / elapsed, 1), "node_dropped_after_stalls": dropped}  # fmt: skip


def full_sweep() -> dict[str, object]:
    """The 41 x 13 sweep through the CLI, then the report figure."""
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "tropha_cli", "rig", "sweep", "--rig", str(ROOT / "rigs" / "sim.toml"),
               "--lateral", "-20:20:1", "--yaw", "-30:30:5", "--settle-ms", "0", "-o", str(run)]  # fmt: skip
        t0 = time.perf_counter()
        done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if done.returncode != 0:  # say why (say, a stale charger on a loaded machine)
            raise SystemExit(f"the sweep failed (exit {done.returncode}): {done.stderr[-600:]}")
        png = ROOT / "docs" / "rig_report.png"
        subprocess.run([sys.executable, "-m", "tropha_cli", "rig", "report", str(run), "-o", str(png)],
                       check=True, cwd=ROOT, capture_output=True)  # fmt: skip
        report = subprocess.run([sys.executable, "-m", "tropha_cli", "rig", "report", str(run), "--json", "-o",
                                 str(Path(tmp) / "r.png")], check=True, cwd=ROOT, capture_output=True, text=True)  # fmt: skip
    import json

    rep = json.loads(report.stdout)
    sampling_floor = 41 * 13 * 5 * FRAME_PERIOD_S  # 5 samples per point
    return {"points": 41 * 13, "wall_s": round(wall, 2), "baseline_sampling_s": sampling_floor,
            "ratio_to_baseline": round(wall / sampling_floor, 2), "peak_current_a": rep["peak_current_a"],
            "lateral_tolerance_mm": rep["lateral_tolerance_mm"], "yaw_tolerance_deg": rep["yaw_tolerance_deg"],
            "reached_max_offset": rep["reached_max_offset"]}  # fmt: skip


def main() -> int:
    quick = "--quick" in sys.argv[1:]
    soak_s = 3.0 if quick else 60.0
    results: dict[str, object] = {"overhead": overhead()}
    results["listener_virtual"] = keep_up("virtual", soak_s)
    results["listener_slcan"] = keep_up("slcan", soak_s)
    results["sweep_41x13"] = full_sweep()
    results["quick"] = quick
    o, v, s, w = (
        results[k] for k in ("overhead", "listener_virtual", "listener_slcan", "sweep_41x13")
    )
    assert (
        isinstance(o, dict) and isinstance(v, dict) and isinstance(s, dict) and isinstance(w, dict)
    )
    rows = [
        ("overhead per point, median", f"< {TARGET_OVERHEAD_MS:g} ms", f"{o['overhead_ms_median']:.2f} ms",
         f"status query {o['baseline_status_query_ms_median']:.2f} ms "
         f"(x{o['overhead_ms_median'] / o['baseline_status_query_ms_median']:.1f})"),
        (f"listener 2000 frames/s, virtual, {soak_s:g} s", "0 lost", f"{v['lost']} lost, {v['received']}/{v['sent']}",
         f"{v['frames_per_s']:.0f} frames/s sent"),
        (f"listener 2000 frames/s, SLCAN pty, {soak_s:g} s", "0 lost", f"{s['lost']} lost, {s['received']}/{s['sent']}",
         f"{s['frames_per_s']:.0f} frames/s sent"),
        ("41 x 13 sweep, zero settle, fast motion", f"< {TARGET_SWEEP_S:g} s", f"{w['wall_s']:.1f} s",
         f"sampling alone {w['baseline_sampling_s']:.1f} s (x{w['ratio_to_baseline']:.2f})"),
    ]  # fmt: skip
    width = max(len(r[0]) for r in rows)
    print(f"{'figure':<{width}}  {'target':<10}  {'measured':<28}  baseline")
    for name, target, measured, baseline in rows:
        print(f"{name:<{width}}  {target:<10}  {measured:<28}  {baseline}")
    print(f"(overhead breakdown, ms: move {o['move_ms_median']:.2f}, sample {o['sample_ms_median']:.2f}, "
          f"record {o['record_ms_median']:.2f}, motion subtracted {o['motion_ms_per_point']:.3f})")  # fmt: skip
    print(f"wrote {write_results('rig', results)}")
    ok = (o["overhead_ms_median"] < TARGET_OVERHEAD_MS and v["lost"] == 0 and s["lost"] == 0
          and v["received"] >= v["sent"] and s["received"] >= s["sent"] and w["wall_s"] < TARGET_SWEEP_S)  # fmt: skip
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
