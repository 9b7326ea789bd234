"""Run the docking procedure on devices: one loop for the simulated world and the live robot.

The loop executes each command of ``procedure.step`` on a ``Base``, a ``CameraSource`` and a
charger, turns what came back into an observation (``perception``) and steps again. Whatever
ends it (done, failed, Ctrl-C, a device fault) the base is stopped and the charger switched off
before it returns (``finally``). A ``Recorder`` sees every command, observation and raw input,
which is how runs become MCAP logs (``tropha_cli.dock.run.dock_log``) and traces for people.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Protocol

from tropha_cli.bank.features import to_gray8
from tropha_cli.bank.scoring import BankMatcher
from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.procedure.perception import sight_marker, sight_receiver
from tropha_cli.errors import DeviceError
from tropha_cli.estimate.viewpoint import DEFAULT_VIEW_CUES, ViewCues
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.hw.base import Base
from tropha_cli.vision.frames import CameraSource, Frame

log = logging.getLogger(__name__)


class Clock(Protocol):
    """Time as the devices see it: simulated, or the wall clock live."""

    def now_ns(self) -> int: ...

    def sleep(self, seconds: float) -> None: ...


class ChargerSwitch(Protocol):
    """The charger as the procedure needs it: on, off, the receiver current now."""

    def enable(self) -> None: ...

    def disable(self) -> None: ...

    def current_a(self) -> float: ...


@dataclass
class Devices:
    """What the procedure drives."""

    base: Base
    camera: CameraSource
    charger: ChargerSwitch
    clock: Clock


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

    @classmethod
    def of(cls, matcher: BankMatcher, config: proc.ProcedureConfig) -> Perception:
        """The perception a run with these settings uses (the matcher verifying as they say)."""
        verifying = matcher.configured(replace(matcher.config, ransac=config.ransac))
        return cls(verifying, config.marker_timeout_ms, config.view_cues)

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
        marker = sight_marker(to_gray8(frame.image), state.receiver, self.marker_timeout_ms)
        return proc.MarkerSeen(frame.t_ns, odometry, marker)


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
    """Run the procedure to its end on ``devices``; the base stopped, the charger off after."""
    state, cmd = proc.start(context)
    started = devices.clock.now_ns()
    counts = {"commands": 0, "moves": 0, "looks": 0}
    current_a = 0.0
    try:
        while not isinstance(cmd, proc.Finish):
            if counts["commands"] >= max_commands:
                cmd = proc.stop_with(state, "timeout", f"no end after {max_commands} commands")
                break
            if recorder is not None:
                recorder.command(devices.clock.now_ns(), cmd, state)
            if on_command is not None:
                on_command(cmd)
            counts["commands"] += 1
            obs = _execute(cmd, state, context, devices, perception, recorder, counts)
            if isinstance(obs, proc.ChargerRead):
                current_a = obs.current_a
            if recorder is not None:
                recorder.observation(obs, state)
            state, cmd = proc.step(state, obs)
    except KeyboardInterrupt:
        cmd = proc.stop_with(state, proc.INTERRUPTED, f"interrupted in phase {state.phase}")
    except DeviceError as err:
        cmd = proc.stop_with(state, "hardware_fault", f"{err.message} (in phase {state.phase})")
    finally:
        _safe_stop(devices)
    ended = devices.clock.now_ns()
    if recorder is not None:
        recorder.command(ended, cmd, state)
    return RunResult(
        cmd, state, counts["commands"], counts["moves"], counts["looks"], started, ended, current_a
    )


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
        frame = devices.camera.read()
        if recorder is not None:
            recorder.frame(frame, cmd.target)
        return perception.observe(context, state, cmd.target, frame, devices.base.odometry())
    if isinstance(cmd, proc.Move):
        counts["moves"] += 1
        plan = cmd.plan
        for kind, amount in (
            ("turn", plan.rotate1_rad),
            ("drive", plan.straight_m),
            ("turn", plan.rotate2_rad),
        ):
            if amount != 0.0:
                getattr(devices.base, kind)(amount)
        return proc.Moved(devices.clock.now_ns(), devices.base.odometry())
    if isinstance(cmd, proc.Charge):
        if cmd.enable:
            devices.charger.enable()
        else:
            devices.charger.disable()
        if cmd.wait_s > 0:
            devices.clock.sleep(cmd.wait_s)
        return proc.ChargerRead(devices.clock.now_ns(), devices.charger.current_a())
    raise TypeError(f"cannot execute {cmd!r}")


def _safe_stop(devices: Devices) -> None:
    """Stop the wheels and switch the charger off; a failure of one must not skip the other."""
    for what, action in (
        ("stop the base", devices.base.stop),
        ("disable the charger", devices.charger.disable),
    ):
        try:
            action()
        except Exception as err:  # noqa: BLE001 - the other must still run; the user is told
            log.error("could not %s: %s", what, err)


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
