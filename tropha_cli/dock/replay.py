"""Replay a logged docking run through the procedure and compare every decision.

Nothing moves: the logged robot moved as it was commanded then. Each logged observation is
rebuilt (perception runs again on the logged image, so a changed bank or setting can be tried
on an old run) and fed to ``procedure.step``; the command it gives must equal the logged one.
A command's ``reason`` is text for people: one that only reads differently (an override's
threshold quoted in it, a degree of belief a digit off) is the same decision, counted apart as
reworded. Pure: a read log and a context in, a report out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tropha_cli.dock import procedure as proc
from tropha_cli.dock.runner import Perception, Recorder
from tropha_cli.hw.camera_source import Frame
from tropha_cli.logs.dock_log import DockLog, odometry_of


@dataclass(frozen=True)
class Divergence:
    """The first decision that differs: where, and what each said."""

    index: int  # command number, from 0
    t_ns: int
    phase: str
    logged: dict[str, Any]
    replayed: dict[str, Any]

    def describe(self) -> str:
        keys = sorted(set(self.logged) | set(self.replayed))
        diffs = [
            f"{k}: logged {self.logged.get(k)!r}, replayed {self.replayed.get(k)!r}"
            for k in keys
            if self.logged.get(k) != self.replayed.get(k)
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
    incomplete: str | None = None  # the log ended early (truncated, killed run)
    reworded: int = 0  # decisions that agree but whose reason reads differently
    first_rewording: Divergence | None = None

    @property
    def agrees(self) -> bool:
        return self.divergence is None and self.decisions == self.agreed


def replay(
    log: DockLog, context: proc.Context, perception: Perception, recorder: Recorder | None = None
) -> ReplayReport:
    """Feed the log's observations to the procedure, comparing each command with the logged one."""
    report = ReplayReport()
    state, cmd = proc.start(context)
    t_ns = log.steps[0].observation["t_ns"] if log.steps and log.steps[0].observation else 0
    for index, logged in enumerate(log.steps):
        replayed = cmd.to_json()
        report.decisions += 1
        if recorder is not None:
            recorder.command(t_ns, cmd, state)
        if _decision(replayed) != _decision(logged.command):
            report.divergence = Divergence(index, t_ns, state.phase, logged.command, replayed)
            return report
        if replayed != logged.command:
            report.reworded += 1
            if report.first_rewording is None:
                report.first_rewording = Divergence(
                    index, t_ns, state.phase, logged.command, replayed
                )
        report.agreed += 1
        if isinstance(cmd, proc.Finish):
            report.logged_result = logged.command
            report.replayed_result = replayed
            return report
        if logged.observation is None:
            report.incomplete = f"the log ends after command {index} (phase {state.phase})"
            return report
        obs = _observation(logged.observation, logged.image, cmd, state, context, perception)
        t_ns = obs.t_ns
        if recorder is not None:
            recorder.observation(obs, state)
        state, cmd = proc.step(state, obs)
    report.incomplete = f"the log ends after {len(log.steps)} commands, before a result"
    return report


TEXT_KEYS = ("reason",)  # what a command says for people, not what it decides


def _decision(command: dict[str, Any]) -> dict[str, Any]:
    """A command without its text: what the robot is told to do."""
    return {key: value for key, value in command.items() if key not in TEXT_KEYS}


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
