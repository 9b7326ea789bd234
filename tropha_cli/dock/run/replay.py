"""Replay a logged docking run through the procedure and compare every decision.

Nothing moves: the logged robot moved as it was commanded then. Each logged observation is
rebuilt (perception runs again on the logged image, so a changed bank or setting can be tried
on an old run) and fed to ``procedure.step``; the command it gives, and the estimate it holds,
must be the logged ones: their discrete fields equal, their numbers within a ``Tolerance``
(``tropha_cli.dock.run.agreement``). A command's ``reason`` is text for people: one that only reads
differently (an override's threshold quoted in it, a degree of belief a digit off) is the same
decision, counted apart as reworded. The replay is the runner's own loop, with the log as its
devices (``LoggedRun``): a read log and a context in, a report out.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.run.agreement import REPLAY_TOLERANCE, TEXT_KEYS, Tolerance, compare
from tropha_cli.dock.run.dock_log import DockLog, LoggedStep, odometry_of
from tropha_cli.dock.run.runner import NO_TIME, Perception, Recorder, run
from tropha_cli.errors import DataError
from tropha_cli.geometry.motion import MovePlan
from tropha_cli.geometry.transforms import Pose2D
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
    device_stop: str = ""  # the run ended as a device failed (the runner's stop), and how
    first_rewording: Divergence | None = None
    tolerance: Tolerance = REPLAY_TOLERANCE
    # The largest |logged - replayed| of each numeric field over the agreeing decisions
    largest_difference: dict[str, float] = field(default_factory=dict)

    @property
    def agrees(self) -> bool:
        return self.divergence is None and self.decisions == self.agreed


# The runner's own results when a device fails (runner.run): a log that ends in one is complete,
# though no decision of the procedure's gave it.
DEVICE_STOPS = ("hardware_fault",)


class EndOfLog(Exception):
    """The log holds no more of the run (its report says why): the replay ends here."""


class LoggedRun:
    """A logged run as the runner's ``Devices``: it hands back the log's observations (its
    images, odometry and currents, as they were) and checks each decision of the procedure
    against the logged one, into ``report``. Nothing moves."""

    def __init__(self, log: DockLog, tolerance: Tolerance = REPLAY_TOLERANCE) -> None:
        self.log = log
        self.report = ReplayReport(tolerance=tolerance)
        self._index = 0  # the logged step of the next decision
        self._t_ns = 0
        self._logged: LoggedStep | None = None  # the step whose observation comes next

    def now_ns(self) -> int:
        return self._t_ns

    def decided(self, command: proc.Command, state: proc.State) -> None:
        log, report, index = self.log, self.report, self._index
        if index >= len(log.steps):
            report.incomplete = f"the log ends after {len(log.steps)} commands, before a result"
            raise EndOfLog
        logged = log.steps[index]
        # The command at its logged time (the observation's before it, in logs without one)
        self._t_ns = logged.t_ns if logged.t_ns is not None else self._t_ns
        if index == len(log.steps) - 1 and log.interrupted:
            # The runner's stop, not a decision of the procedure's: nothing to compare it with
            report.incomplete = _interrupted(index, state)
            raise EndOfLog
        self._index += 1
        report.decisions += 1
        replayed = command.to_json()
        logged_decision = {**logged.command, **(logged.estimate or {})}
        replayed_decision = {**replayed, **(estimate_fields(state) if logged.estimate else {})}
        comparison = compare(logged_decision, replayed_decision, report.tolerance)
        if not comparison.agrees:
            # Carried on to the recorder (a trace, the replayed copy), then the replay ends
            report.divergence = Divergence(
                index, self._t_ns, state.phase, logged_decision, replayed_decision,
                comparison.disagree,
            )  # fmt: skip
            return
        for key, difference in comparison.differences.items():
            report.largest_difference[key] = max(
                difference, report.largest_difference.get(key, 0.0)
            )
        reworded = [k for k in TEXT_KEYS if replayed.get(k) != logged.command.get(k)]
        if reworded:
            report.reworded += 1
            if report.first_rewording is None:
                report.first_rewording = Divergence(
                    index, self._t_ns, state.phase, logged.command, replayed, tuple(reworded)
                )
        report.agreed += 1
        if isinstance(command, proc.Finish):
            report.logged_result = logged.command
            report.replayed_result = replayed
            report.retries = state.retries
            return
        if logged.observation is None:
            following = log.steps[index + 1] if index + 1 < len(log.steps) else None
            if following is not None and following.command.get("code") in DEVICE_STOPS:
                # A device failed while carrying this command out: the runner's stop ends the
                # log, a result no decision gives (and no replay can make the device fail).
                report.logged_result = following.command
                report.retries = state.retries
                report.device_stop = following.command.get("reason", "")
                raise EndOfLog
            report.incomplete = (
                _interrupted(index + 1, state)
                if log.interrupted
                else f"the log ends after command {index} (phase {state.phase})"
            )
            raise EndOfLog
        self._logged = logged

    def _observed(self, *kinds: str) -> dict[str, Any]:
        """The logged observation of the decision just checked; EndOfLog after a divergence."""
        if self.report.divergence is not None or self._logged is None:
            raise EndOfLog
        detail = self._logged.observation
        assert detail is not None
        if detail["observation"] not in kinds:
            raise DataError(
                f"{self.log.path}: command {self._index - 1} is followed by a "
                f"{detail['observation']} observation, where it needs a {' or '.join(kinds)}",
                hint="the log was changed or damaged; replay another copy of it",
            )
        self._t_ns = int(detail["t_ns"])
        return detail

    def marker_cut_short(self) -> bool:
        """Whether the logged search for the marker in the image just looked at was cut short."""
        detail = self._logged.observation if self._logged is not None else None
        return bool(detail and detail.get("marker_cut_short"))

    def look(self) -> tuple[Frame, Pose2D]:
        detail = self._observed("Sighting", "MarkerSeen")
        assert self._logged is not None
        if self._logged.image is None:
            raise DataError(
                f"{self.log.path} has no image for the observation at {self._t_ns} ns",
                hint="the log is cut short or damaged; replay another copy of it",
            )
        return Frame(self._logged.image, self._t_ns), odometry_of(detail)

    def move(self, plan: MovePlan) -> tuple[int, Pose2D]:
        detail = self._observed("Moved")
        return self._t_ns, odometry_of(detail)

    def charge(self, enable: bool, wait_s: float) -> tuple[int, float, float | None]:
        detail = self._observed("ChargerRead")
        share = detail.get("battery_share")  # logs before it have none
        return self._t_ns, float(detail["current_a"]), None if share is None else float(share)

    def stop(self) -> None:
        """Nothing to stop: the logged robot was stopped when the run ended."""


def replay(
    log: DockLog,
    context: proc.Context,
    perception: Perception,
    recorder: Recorder | None = None,
    tolerance: Tolerance = REPLAY_TOLERANCE,
) -> ReplayReport:
    """Feed the log's observations to the procedure, comparing each decision with the logged one
    (the runner's loop, on the log as its devices)."""
    logged = LoggedRun(log, tolerance)
    # Perception again takes no time; where the logged run's marker search was cut short by its
    # budget (a live run on a busy host), it is again, as logged.
    perception = replace(perception, clock=NO_TIME, cut_short_in_log=logged.marker_cut_short)
    try:
        ran = run(context, logged, perception, recorder, max_commands=len(log.steps) + 1)
    except EndOfLog:
        return logged.report
    if ran.finish.code == proc.INTERRUPTED and logged.report.logged_result is None:
        raise KeyboardInterrupt  # Ctrl-C during the replay (the runner stopped it): the CLI's
    return logged.report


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
