"""Run the docking procedure on devices: one loop for the live robot, the simulated world and
a replayed log.

The loop hands each command of ``procedure.step`` to its ``Devices``, turns what came back into
an observation (``Perception``: images are matched here, whoever took them) and steps again.
Three kinds of devices: a ``Robot`` (a ``Base``, a ``CameraSource``, a charger and a clock: the
real ones, or the simulated world's), and a logged run (``dock.run.replay.LoggedRun``), which
hands back the log's observations and checks each decision against the logged one. Whatever
ends a run (done, failed, Ctrl-C, a device fault) the devices are stopped before it returns
(``finally``): the base stopped, the charger off. A ``Recorder`` sees every command, observation
and raw input, which is how runs become MCAP logs (``dock.run.dock_log``) and traces for people.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from tropha_cli.bank.features import to_gray8
from tropha_cli.bank.scoring import BankMatcher, Scores
from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.procedure.perception import (
    ReceiverSighting,
    score_at_match_size,
    sight_marker,
    sight_receiver,
    sighting_from_scores,
)
from tropha_cli.dock.procedure.receivers import ReceiverType, Transmitter
from tropha_cli.errors import DeviceError
from tropha_cli.estimate.viewpoint import DEFAULT_VIEW_CUES, ViewCues
from tropha_cli.geometry.motion import MovePlan
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.hw.base import Base
from tropha_cli.vision.frames import CameraSource, Frame
from tropha_cli.vision.marker import MarkerPose

log = logging.getLogger(__name__)


class Clock(Protocol):
    """Time as the devices see it: simulated, or the wall clock live."""

    def now_ns(self) -> int: ...

    def sleep(self, seconds: float) -> None: ...


class ChargerSwitch(Protocol):
    """The charger as the procedure needs it: on, off, and one reading now: the receiver
    current (A) and the receiver battery's state of charge (0..1; None when the charger does
    not report it)."""

    def enable(self) -> None: ...

    def disable(self) -> None: ...

    def charger_reading(self) -> tuple[float, float | None]: ...


def NO_TIME() -> float:  # noqa: N802 - a clock constant, read like time.perf_counter
    """The clock of a world where perception takes no time (the simulated one, a replay)."""
    return 0.0


class Devices(Protocol):
    """What the runner carries the procedure's commands out on (see the module docstring)."""

    def now_ns(self) -> int: ...

    def decided(self, command: proc.Command, state: proc.State) -> None:
        """Each decision of the procedure, before it is carried out (a replay checks it)."""

    def look(self) -> tuple[Frame, Pose2D]:
        """An image, and the odometry when it was taken."""

    def move(self, plan: MovePlan) -> tuple[int, Pose2D]:
        """Carry out a move; when it ended, and the odometry then."""

    def charge(self, enable: bool, wait_s: float) -> tuple[int, float, float | None]:
        """Switch the charger, wait; when it was read, the receiver current (A) and the
        receiver battery's share (None: not reported)."""

    def stop(self) -> None:
        """Leave the devices safe: the base stopped, the charger off."""


@dataclass
class Robot:
    """A robot's devices: the real ones live, the simulated world's in ``--sim``."""

    base: Base
    camera: CameraSource
    charger: ChargerSwitch
    clock: Clock

    def now_ns(self) -> int:
        return self.clock.now_ns()

    def decided(self, command: proc.Command, state: proc.State) -> None:
        """A robot does what it is told."""

    def look(self) -> tuple[Frame, Pose2D]:
        return self.camera.read(), self.base.odometry()

    def move(self, plan: MovePlan) -> tuple[int, Pose2D]:
        for kind, amount in (
            ("turn", plan.rotate1_rad),
            ("drive", plan.straight_m),
            ("turn", plan.rotate2_rad),
        ):
            if amount != 0.0:
                getattr(self.base, kind)(amount)
        return self.clock.now_ns(), self.base.odometry()

    def charge(self, enable: bool, wait_s: float) -> tuple[int, float, float | None]:
        if enable:
            self.charger.enable()
        else:
            self.charger.disable()
        if wait_s > 0:
            self.clock.sleep(wait_s)
        return self.clock.now_ns(), *self.charger.charger_reading()

    def stop(self) -> None:
        """Stop the wheels and switch the charger off; a failure of one must not skip the other."""
        for what, action in (
            ("stop the base", self.base.stop),
            ("disable the charger", self.charger.disable),
        ):
            try:
                action()
            except Exception as err:  # noqa: BLE001 - the other must still run; the user is told
                log.error("could not %s: %s", what, err)


class Recorder(Protocol):
    """Sees everything a run does, in order (a log writer, a trace printer, a test)."""

    def command(self, t_ns: int, cmd: proc.Command, state: proc.State) -> None: ...

    def frame(self, frame: Frame, target: str) -> None: ...

    def observation(self, obs: proc.Observation, state: proc.State) -> None: ...


@dataclass
class Perception:
    """Turns an image into an observation: the bank matcher, the marker's time budget and how
    viewpoints are read from the bank scores (the procedure's settings give both)."""

    matcher: BankMatcher
    marker_timeout_ms: float
    view_cues: ViewCues = DEFAULT_VIEW_CUES
    # What the marker detection's time budget is measured on: the host's clock (live); NO_TIME
    # in the simulated world and in replay, where perception takes no time, so the budget
    # picks the detector's stages by their cost alone: the same under any load.
    clock: Callable[[], float] = time.perf_counter
    # In replay: whether the logged run's search for the marker in this image was cut short
    # by its budget (a live run on a busy host); then it is again, as logged.
    cut_short_in_log: Callable[[], bool] | None = None

    @classmethod
    def of(
        cls,
        matcher: BankMatcher,
        config: proc.ProcedureConfig,
        clock: Callable[[], float] = time.perf_counter,
    ) -> Perception:
        """The perception a run with these settings uses (the matcher verifying as they say)."""
        verifying = matcher.configured(replace(matcher.config, ransac=config.ransac))
        return cls(verifying, config.marker_timeout_ms, config.view_cues, clock)

    def observe(
        self, context: proc.Context, state: proc.State, target: str, frame: Frame, odometry: Pose2D
    ) -> proc.Observation:
        """The observation of ``frame`` for a ``Look(target)``."""
        if target == "receiver":
            sighting = sight_receiver(
                frame.image,
                self.matcher,
                list(context.receivers),
                context.transmitter,
                cues=self.view_cues,
            )
            return proc.Sighting(frame.t_ns, odometry, sighting)
        assert state.receiver is not None
        if self.cut_short_in_log is not None and self.cut_short_in_log():
            return proc.MarkerSeen(frame.t_ns, odometry, MarkerPose(found=False, timed_out=True))
        gray = to_gray8(frame.image)
        marker = sight_marker(gray, state.receiver, self.marker_timeout_ms, self.clock)
        return proc.MarkerSeen(frame.t_ns, odometry, marker)

    def sight(
        self, frame: Frame, receivers: Sequence[ReceiverType] | None, transmitter: Transmitter
    ) -> FrameSight:
        """What this perception makes of ``frame`` alone: its bank scores, and (when the
        receiver types are known) the receiver's place and the best match's marker."""
        scores, factor = score_at_match_size(frame.image, self.matcher)
        if not receivers:
            return FrameSight(frame, scores)
        sighting = sighting_from_scores(
            scores, self.matcher, list(receivers), transmitter, factor, cues=self.view_cues
        )
        best = int(np.argmax(scores.inliers)) // scores.inliers.shape[1]
        gray = to_gray8(frame.image)
        marker = sight_marker(gray, receivers[best], self.marker_timeout_ms, self.clock)
        return FrameSight(frame, scores, sighting, marker)


@dataclass(frozen=True)
class FrameSight:
    """One frame through the perception alone (``perceive``)."""

    frame: Frame
    scores: Scores
    sighting: ReceiverSighting | None = None  # with the receiver types: its place
    marker: MarkerPose | None = None  # the best match's marker, searched for in the frame


def perceive(
    frames: Iterable[Frame],
    perception: Perception,
    receivers: Sequence[ReceiverType] | None,
    transmitter: Transmitter,
) -> Iterator[FrameSight]:
    """The runner's perception-only mode, for images without a run (a bag tropha did not
    write): each frame as the procedure's perception sees it, with no procedure deciding."""
    for frame in frames:
        yield perception.sight(frame, receivers, transmitter)


@dataclass
class RunResult:
    """How a run ended, and its counts."""

    finish: proc.Finish
    state: proc.State
    commands: int = 0
    moves: int = 0
    looks: int = 0
    started_ns: int = 0
    ended_ns: int = 0
    current_a: float = 0.0  # the last charging current the procedure read
    estimates: list[proc.Estimate] = field(default_factory=list)  # each new one, in order

    @property
    def duration_s(self) -> float:
        return (self.ended_ns - self.started_ns) / 1e9


def run(
    context: proc.Context,
    devices: Devices,
    perception: Perception,
    recorder: Recorder | None = None,
    *,
    max_commands: int = 500,
    on_command: Callable[[proc.Command], None] | None = None,
) -> RunResult:
    """Run the procedure to its end on ``devices``; the devices stopped after."""
    state, cmd = proc.start(context)
    started = devices.now_ns()
    counts = {"commands": 0, "moves": 0, "looks": 0}
    current_a = 0.0
    estimates: list[proc.Estimate] = []
    try:
        while not isinstance(cmd, proc.Finish):
            if counts["commands"] >= max_commands:
                cmd = proc.stop_with(state, "timeout", f"no end after {max_commands} commands")
                break
            devices.decided(cmd, state)
            if recorder is not None:
                recorder.command(devices.now_ns(), cmd, state)
            if on_command is not None:
                on_command(cmd)
            counts["commands"] += 1
            obs = _execute(cmd, state, context, devices, perception, recorder, counts)
            if isinstance(obs, proc.ChargerRead):
                current_a = obs.current_a
            if recorder is not None:
                recorder.observation(obs, state)
            state, cmd = proc.step(state, obs)
            if state.estimate is not None and (
                not estimates or state.estimate is not estimates[-1]
            ):
                estimates.append(state.estimate)
        else:
            devices.decided(cmd, state)  # the procedure's result (not the runner's own stop)
    except KeyboardInterrupt:
        cmd = proc.stop_with(state, proc.INTERRUPTED, f"interrupted in phase {state.phase}")
    except DeviceError as err:
        cmd = proc.stop_with(state, "hardware_fault", f"{err.message} (in phase {state.phase})")
    finally:
        devices.stop()
    ended = devices.now_ns()
    if recorder is not None:
        recorder.command(ended, cmd, state)
    return RunResult(
        cmd, state, counts["commands"], counts["moves"], counts["looks"], started, ended, current_a,
        estimates,
    )  # fmt: skip


def _execute(
    cmd: proc.Command,
    state: proc.State,
    context: proc.Context,
    devices: Devices,
    perception: Perception,
    recorder: Recorder | None,
    counts: dict[str, int],
) -> proc.Observation:
    if isinstance(cmd, proc.Look):
        counts["looks"] += 1
        frame, odometry = devices.look()
        if recorder is not None:
            recorder.frame(frame, cmd.target)
        return perception.observe(context, state, cmd.target, frame, odometry)
    if isinstance(cmd, proc.Move):
        counts["moves"] += 1
        return proc.Moved(*devices.move(cmd.plan))
    if isinstance(cmd, proc.Charge):
        return proc.ChargerRead(*devices.charge(cmd.enable, cmd.wait_s))
    raise TypeError(f"cannot execute {cmd!r}")


class Recorders:
    """Several recorders as one (a log writer and a trace printer)."""

    def __init__(self, *recorders: Recorder | None) -> None:
        self.recorders = [r for r in recorders if r is not None]

    def command(self, t_ns: int, cmd: proc.Command, state: proc.State) -> None:
        for r in self.recorders:
            r.command(t_ns, cmd, state)

    def frame(self, frame: Frame, target: str) -> None:
        for r in self.recorders:
            r.frame(frame, target)

    def observation(self, obs: proc.Observation, state: proc.State) -> None:
        for r in self.recorders:
            r.observation(obs, state)
