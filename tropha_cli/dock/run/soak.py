"""A soak that proves nothing is lost: many simulated trials with a real robot's errors drawn at
random and each fault kind in a share of them; every trial must leave a complete log that
replays with --check's comparison, and every failure must be named with its Nav2 code.

``benchmarks/bench_soak.py`` runs 1000 trials (``make bench``); ``tests/dock/test_soak.py`` a
50-trial variant in CI.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from tropha_cli.dock.procedure.machine import ProcedureConfig
from tropha_cli.dock.procedure.nav2 import NAMES, NONE
from tropha_cli.dock.run import trials as sim_trials
from tropha_cli.dock.run.trials import FAULT_KINDS
from tropha_cli.sim.world import docking_world as world
from tropha_cli.sim.world.errors import ErrorSpread, RobotErrors

FAULT_SHARE = 0.10  # of the trials, for each kind
# The errors a real robot has, drawn per trial (docs/simulation.md): a mount off by up to
# 2 deg / 10 mm, wheels 1 % unequal, focal length 1 % off, and the image's noise and light.
SOAK_SPREAD = ErrorSpread(mount_yaw_deg=2.0, mount_x_mm=10.0, mount_y_mm=10.0, wheel=0.01,
                          focal_scale=0.01)  # fmt: skip
SOAK_ERRORS = RobotErrors(noise_sigma=3.0, gain=0.9, offset=5.0)
FAILED_CODES = set(NAMES) - {NONE}


def soak_specs(count: int, seed: int) -> list[sim_trials.TrialSpec]:
    """``count`` trials: random receivers, starts and errors; each fault kind in 10 % of them
    (drawn from their own stream: the same trials whatever ``count``)."""
    names = tuple(s.name for s in world.RECEIVERS if s.in_bank)
    specs = sim_trials.draw_trials(count, seed, names, errors=SOAK_ERRORS, spread=SOAK_SPREAD)
    out = []
    for spec in specs:
        draw = float(np.random.default_rng([seed, spec.index, 11]).random())
        slot = int(draw / FAULT_SHARE)
        kind = FAULT_KINDS[slot] if slot < len(FAULT_KINDS) else None
        out.append(replace(spec, faults=sim_trials.faults_named([kind] if kind else [])))
    return out


def fault_name(spec: sim_trials.TrialSpec) -> str:
    f = spec.faults
    for kind, on in zip(
        FAULT_KINDS,
        (f.marker_covered, f.dead_charger, f.push_after_align_m > 0, f.camera_dead),
        strict=True,
    ):
        if on:
            return kind
    return "none"


def replay_log(path: Path) -> dict[str, Any]:
    """One soak log replayed as ``tropha dock --replay --json`` reports it (for the workers)."""
    from tropha_cli.dock.run.replay_file import replay_file

    return replay_file(path)


def run_soak(folder: Path, count: int, seed: int, log_dir: Path, jobs: int) -> dict[str, Any]:
    """Run the soak's trials with logs into ``log_dir`` and replay every log, on ``jobs``
    processes; what was lost, if anything."""
    from tropha_cli.dock.run.fleet import run_all

    specs = soak_specs(count, seed)
    outcomes = sim_trials.run_trials(folder, specs, ProcedureConfig(), jobs, log_dir=log_dir)
    by_index = {o.trial.index: o for o in outcomes if o.trial is not None}
    logs = sorted(log_dir.glob("trial-*.mcap"))
    reports = run_all(replay_log, logs, jobs=jobs)
    # A log that does not replay is evidence: its first differing decision goes in the report
    # (and the log stays where it was written, for the caller to keep).
    disagree = [
        {"log": r["log"], "divergence": r.get("divergence"), "incomplete": r.get("incomplete")}
        for r in reports
        if not r.get("agrees")
    ]
    unnamed = [  # a failure must carry a Nav2 code that says it failed
        o.trial.index
        for o in outcomes
        if o.trial is not None and not o.docked and o.to_json()["error_code"] not in FAILED_CODES
    ]
    by_fault: dict[str, dict[str, int]] = {}
    for spec in specs:
        outcome = by_index.get(spec.index)
        row = by_fault.setdefault(fault_name(spec), {"trials": 0, "docked": 0})
        row["trials"] += 1
        row["docked"] += int(outcome is not None and outcome.docked)
    codes: dict[str, int] = {}
    for o in outcomes:
        name = o.to_json()["error_name"]
        codes[name] = codes.get(name, 0) + 1
    return {
        "trials": count,
        "finished": len(outcomes),  # a trial that raised would be missing here
        "logs": len(logs),
        "logs_replay_and_agree": len(reports) - len(disagree),
        "disagree": disagree,
        "failures_without_a_nav2_code": unnamed,
        "nav2_codes": codes,
        "by_fault": by_fault,
        "docked_without_fault": _share(by_fault.get("none")),
    }


def _share(row: dict[str, int] | None) -> float:
    return row["docked"] / row["trials"] if row and row["trials"] else math.nan
