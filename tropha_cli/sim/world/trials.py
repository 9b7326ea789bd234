"""Seeded docking trials in the simulated world, and their summary.

A trial: a random receiver type and pose, the transmitter 0.5-1.5 m away at any bearing,
facing it; the procedure runs through the runner on the world as on a robot. The summary's
misalignment is the TRUE one between the coils at the end, from the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tropha_cli.bank.scoring import BankMatcher
from tropha_cli.dock import procedure as proc
from tropha_cli.dock.runner import Devices, Perception, Recorder, run
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.sim.world import docking_world as world


@dataclass(frozen=True)
class TrialSpec:
    """One trial's draw: receiver type and pose, start pose, seed, faults."""

    index: int
    seed: int
    receiver: str
    receiver_pose: Pose2D
    start: Pose2D
    faults: world.Faults = world.Faults()

    @property
    def start_distance_m(self) -> float:
        return math.hypot(
            self.start.x_m - self.receiver_pose.x_m, self.start.y_m - self.receiver_pose.y_m
        )


@dataclass
class TrialResult:
    """How one trial ended, with the world's truth."""

    spec: TrialSpec
    code: str
    message: str
    accepted_robot: str | None
    misalignment: world.CoilMisalignment
    current_a: float
    alignment_moves: int
    moves: int
    looks: int
    sim_time_s: float
    trace: list[str] = field(default_factory=list)

    @property
    def docked(self) -> bool:
        return self.code == proc.DOCKED

    @property
    def recognition_correct(self) -> bool | None:
        """Whether the accepted type is the true one (None when nothing was accepted)."""
        return None if self.accepted_robot is None else self.accepted_robot == self.spec.receiver

    def to_json(self) -> dict[str, Any]:
        return {
            "index": self.spec.index,
            "seed": self.spec.seed,
            "receiver": self.spec.receiver,
            "start_distance_m": self.spec.start_distance_m,
            "code": self.code,
            "message": self.message,
            "accepted_robot": self.accepted_robot,
            "misalignment": self.misalignment.to_json(),
            "current_a": self.current_a,
            "alignment_moves": self.alignment_moves,
            "moves": self.moves,
            "looks": self.looks,
            "sim_time_s": self.sim_time_s,
        }


def draw_trials(
    count: int,
    seed: int,
    names: tuple[str, ...],
    start_distance_m: tuple[float, float] = (0.5, 1.5),
    faults: world.Faults = world.Faults(),
) -> list[TrialSpec]:
    """``count`` trials drawn from one seed (trial i is the same whatever ``count`` is)."""
    out = []
    for i in range(count):
        rng = np.random.default_rng([seed, i])
        name, receiver_pose, start = world.random_trial(rng, names, start_distance_m)
        out.append(TrialSpec(i, seed * 100_003 + i, name, receiver_pose, start, faults))
    return out


def run_trial(
    spec: TrialSpec,
    context: proc.Context,
    matcher: BankMatcher,
    recorder: Recorder | None = None,
    on_command: Any = None,
) -> tuple[TrialResult, world.DockingWorld]:
    """Run one trial to its end; the result and the world as it was left."""
    sim = world.DockingWorld(
        world.build_receiver(spec.receiver), spec.receiver_pose, spec.start, spec.seed, spec.faults
    )
    devices = Devices(base=sim, camera=sim, charger=sim, clock=sim)
    perception = Perception(matcher, context.config.marker_timeout_ms)
    outcome = run(context, devices, perception, recorder, on_command=on_command)
    state = outcome.state
    accepted = state.receiver.name if state.receiver is not None else None
    current = sim.charging_current_a() if outcome.finish.docked else 0.0
    if outcome.finish.docked:
        # The runner switched the charger off on its way out; the current it had is the one
        # the procedure confirmed. Measure the coils as they are left.
        sim.charging = True
        current = sim.charging_current_a()
        sim.charging = False
    result = TrialResult(
        spec,
        outcome.finish.code,
        outcome.finish.message,
        accepted,
        sim.coil_misalignment(),
        current,
        state.alignment_moves,
        outcome.moves,
        outcome.looks,
        outcome.duration_s,
    )
    return result, sim


def summarise(results: list[TrialResult], wall_s: float) -> dict[str, Any]:
    """The summary object of ``tropha dock --sim --json`` (README, docking)."""
    n = len(results)
    docked = [r for r in results if r.docked]
    recognised = [r.recognition_correct for r in results if r.recognition_correct is not None]
    failures: dict[str, int] = {}
    for r in results:
        if not r.docked:
            failures[r.code] = failures.get(r.code, 0) + 1

    def pct(values: list[float], q: float) -> float | None:
        return float(np.percentile(values, q)) if values else None

    lateral = [abs(r.misalignment.lateral_m) * 1000 for r in docked]
    yaw = [abs(math.degrees(r.misalignment.yaw_rad)) for r in docked]
    gap = [r.misalignment.gap_m * 1000 for r in docked]
    return {
        "trials": n,
        "success_rate": len(docked) / n if n else 0.0,
        "recognition_accuracy": (sum(recognised) / len(recognised)) if recognised else None,
        "final_misalignment": {
            "lateral_mm_p95": pct(lateral, 95),
            "yaw_deg_p95": pct(yaw, 95),
            "gap_mm_median": pct(gap, 50),
        },
        "charging_current_a_median": pct([r.current_a for r in docked], 50),
        "charging_current_a_min": min((r.current_a for r in docked), default=None),
        "moves_median": pct([float(r.alignment_moves) for r in results], 50),
        "sim_time_s_median": pct([r.sim_time_s for r in results], 50),
        "failures": failures,
        "wall_s": wall_s,
    }
