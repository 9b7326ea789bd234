"""Replay a logged docking run through the procedure and compare every decision.

Nothing moves: the logged robot moved as it was commanded then. Each logged observation is
rebuilt (perception runs again on the logged image, so a changed bank or setting can be tried
on an old run) and fed to ``procedure.step``; the command it gives, and the estimate it holds,
must be the logged ones: their discrete fields equal, their numbers within a ``Tolerance``
(``tropha_cli.dock.run.agreement``). A command's ``reason`` is text for people: one that only reads
differently (an override's threshold quoted in it, a degree of belief a digit off) is the same
decision, counted apart as reworded. Pure: a read log and a context in, a report out.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.run.agreement import REPLAY_TOLERANCE, TEXT_KEYS, Tolerance, compare
from tropha_cli.dock.run.dock_log import DockLog, odometry_of
from tropha_cli.dock.run.runner import Perception, Recorder
from tropha_cli.vision.frames import Frame


@dataclass(frozen=True)
class Divergence:
    """The first decision that differs: where, and what each said."""

    index: int  # command number, from 0
    t_ns: int
    phase: str
    logged: dict[str, Any]
    replayed: dict[str, Any]
    keys: tuple[str, ...]  # the fields that differ

    def describe(self) -> str:
        diffs = [
            f"{k}: logged {self.logged.get(k)!r}, replayed {self.replayed.get(k)!r}"
            for k in self.keys
        ]
        return f"command {self.index} (phase {self.phase}): " + "; ".join(diffs)


@dataclass
class ReplayReport:
    """How a replay went: decisions compared, the first divergence, the logged result."""

    decisions: int = 0
    agreed: int = 0
    divergence: Divergence | None = None
    logged_result: dict[str, Any] | None = None
    replayed_result: dict[str, Any] | None = None
    retries: int = 0  # the replayed procedure's back-off-and-retry rounds at its result
    incomplete: str | None = None  # the log ended early (truncated, killed run)
    reworded: int = 0  # decisions that agree but whose reason reads differently
    first_rewording: Divergence | None = None
    tolerance: Tolerance = REPLAY_TOLERANCE
    # The largest |logged - replayed| of each numeric field over the agreeing decisions
    largest_difference: dict[str, float] = field(default_factory=dict)

    @property
    def agrees(self) -> bool:
        return self.divergence is None and self.decisions == self.agreed


def replay(
    log: DockLog,
    context: proc.Context,
    perception: Perception,
    recorder: Recorder | None = None,
    tolerance: Tolerance = REPLAY_TOLERANCE,
) -> ReplayReport:
    """Feed the log's observations to the procedure, comparing each decision with the logged one."""
    report = ReplayReport(tolerance=tolerance)
    state, cmd = proc.start(context)
    t_ns = 0
    last = len(log.steps) - 1
    for index, logged in enumerate(log.steps):
        # The command at its logged time (the observation's before it, in logs without one)
        t_ns = logged.t_ns if logged.t_ns is not None else t_ns
        if index == last and log.interrupted:
            # The runner's stop, not a decision of the procedure's: nothing to compare it with
            report.incomplete = _interrupted(index, state)
            return report
        replayed = cmd.to_json()
        report.decisions += 1
        if recorder is not None:
            recorder.command(t_ns, cmd, state)
        logged_decision = {**logged.command, **(logged.estimate or {})}
        replayed_decision = {**replayed, **(estimate_fields(state) if logged.estimate else {})}
        comparison = compare(logged_decision, replayed_decision, tolerance)
        if not comparison.agrees:
            report.divergence = Divergence(
                index, t_ns, state.phase, logged_decision, replayed_decision, comparison.disagree
            )
            return report
        for key, difference in comparison.differences.items():
            report.largest_difference[key] = max(
                difference, report.largest_difference.get(key, 0.0)
            )
        reworded = [k for k in TEXT_KEYS if replayed.get(k) != logged.command.get(k)]
        if reworded:
            report.reworded += 1
            if report.first_rewording is None:
                report.first_rewording = Divergence(
                    index, t_ns, state.phase, logged.command, replayed, tuple(reworded)
                )
        report.agreed += 1
        if isinstance(cmd, proc.Finish):
            report.logged_result = logged.command
            report.replayed_result = replayed
            report.retries = state.retries
            return report
        if logged.observation is None:
            report.incomplete = (
                _interrupted(index + 1, state)
                if log.interrupted
                else f"the log ends after command {index} (phase {state.phase})"
            )
            return report
        obs = _observation(logged.observation, logged.image, cmd, state, context, perception)
        t_ns = obs.t_ns
        if recorder is not None:
            recorder.observation(obs, state)
        state, cmd = proc.step(state, obs)
    report.incomplete = f"the log ends after {len(log.steps)} commands, before a result"
    return report


def _interrupted(decisions: int, state: proc.State) -> str:
    return f"the run was interrupted (Ctrl-C) after {decisions} decisions (phase {state.phase})"


def estimate_fields(state: proc.State) -> dict[str, Any]:
    """What a state's estimate decides, as a log's DockEvent records it beside each command: the
    robot (and so its coil side) and whether it was accepted. Its viewpoint and degree of belief
    are not decisions; the moves they lead to are compared."""
    est = state.estimate
    return {
        "robot_type": "" if est is None else est.robot,
        "accepted": False if est is None else bool(est.accepted),
    }


def _observation(
    detail: dict[str, Any],
    image: Any,
    cmd: proc.Command,
    state: proc.State,
    context: proc.Context,
    perception: Perception,
) -> proc.Observation:
    t_ns = int(detail["t_ns"])
    kind = detail["observation"]
    if kind == "ChargerRead":
        return proc.ChargerRead(t_ns, float(detail["current_a"]))
    odometry = odometry_of(detail)
    if kind == "Moved":
        return proc.Moved(t_ns, odometry)
    if image is None:
        raise ValueError(f"the log has no image for the observation at {t_ns} ns")
    assert isinstance(cmd, proc.Look)
    return perception.observe(context, state, cmd.target, Frame(image, t_ns), odometry)
