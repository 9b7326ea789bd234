"""The stage driver: a GRBL 1.1 controller over serial (Grbl v1.1h interface.md / commands.md).

Line responses are ``ok`` / ``error:N``; push messages (``<...>`` status, ``ALARM:N``,
``[MSG:...]``, the banner) may arrive at any time and are handled apart from the stream. Lines
are streamed with character counting inside the 128-byte RX buffer. ``ok`` only means "parsed
and planned": a move is followed by ``G4 P0.001``, whose ``ok`` comes once the planner is empty,
and then a status report must say ``Idle`` at the target before anything is measured.
"""

from __future__ import annotations

import logging
import math
import re
import time
from collections import deque
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol

from tropha_cli.errors import InputError, StageError
from tropha_cli.geometry.coil_pose import Pose
from tropha_cli.hw.serial_port import SerialLike, open_serial
from tropha_cli.hw.stage_config import AxisMap, StageConfig, check_pose
from tropha_cli.protocols.grbl import (
    AXES,
    RT_HOLD,
    RT_RESET,
    RT_STATUS,
    RX_USABLE_BYTES,
    GrblError,
    Setting,
    describe_alarm,
    describe_error,
    read_float,
    step_rounded,
)

log = logging.getLogger(__name__)

SYNC_LINE = (
    "G4 P0.001"  # a dwell: its "ok" comes once all motion is done (interface.md, Synchronization)
)
MM_PER_INCH = 25.4
WCO_REFRESH_MAX = 30  # WCO comes every 10-30 reports, and first after a reset (interface.md)
# The welcome line: "Grbl 1.1h ['$' for help]", and forks' variants of it
# ("GrblHAL 1.1f ['$' or '$HELP' for help]", "Grbl 3.4 [FluidNC v3.4.2 (wifi) '$' for help]").
_BANNER_VERSION = re.compile(r"^\S+ (\d+)\.(\d+)")
# Reports carry 3 decimals (interface.md; 4 in inches) and targets go out with 3: each rounds by
# up to 0.0005 units. An arrival is "at the target" within this, and "within one step" within one
# step (1 / $100..$102) plus this: Grbl stops on the nearest whole step, at most half a step off.
REPORT_SLACK = 0.002  # controller units
_ERROR_HINTS: dict[int, str] = {
    GrblError.SYSTEM_GC_LOCK: "the stage is alarm-locked: run 'tropha rig home' (or unlock with $X if it has no switches)",
    GrblError.IDLE_ERROR: "wait until the stage is idle",
    GrblError.GCODE_UNDEFINED_FEED_RATE: "the rig profile needs a feed rate ([stage] feed_per_min)",
}


class ControllerReset(StageError):
    """The controller printed its banner in the middle of an exchange: it was reset."""


class Stage(Protocol):
    """A positioning stage for the coil pair, in dof units (mm, degrees)."""

    state: str  # the controller's state as last seen: Idle, Run, Alarm, ... or unknown

    def move_to(self, pose: Mapping[str, float]) -> Pose:
        """Move, wait until arrived, return the reached pose (on a stepper: the nearest step)."""
        ...

    def stop(self) -> str:
        """Stop any motion now; return the state the stage is left in."""
        ...


@dataclass(frozen=True)
class StatusReport:
    """One ``<...>`` status report; positions in controller units (mm, or degrees on a rotary)."""

    state: str  # Idle, Run, Hold, Jog, Alarm, Door, Check, Home, Sleep
    substate: int | None
    mpos: tuple[float, ...] | None
    wpos: tuple[float, ...] | None
    wco: tuple[float, ...] | None
    feed: float | None
    spindle: float | None
    planner_free: int | None
    rx_free: int | None
    pins: str
    overrides: tuple[int, ...] | None
    line_number: int | None
    raw: str


STATES = ("Idle", "Run", "Hold", "Jog", "Alarm", "Door", "Check", "Home", "Sleep")  # interface.md
# A position as Grbl prints it (printFloat): a sign, digits, a point, 3 decimals (4 in inches).
_COORD = re.compile(r"-?\d+\.\d{3,4}")
MAX_AXES = 6  # grblHAL reports up to 6 axes; Grbl 1.1 three


def parse_status(line: str) -> StatusReport:
    """Parse ``<Idle|MPos:0.000,0.000,0.000|FS:0,0|...>``; fields may be missing or reordered.

    Strict, because a UART drops and repeats bytes and a report has no checksum: a state Grbl
    does not have, a position that is not 3 to 6 numbers as printFloat writes them, or any field
    that does not read is a ValueError (the driver counts such a report and asks again).
    """
    if not (line.startswith("<") and line.endswith(">")) or "<" in line[1:] or ">" in line[:-1]:
        raise ValueError(f"not a status report: {line!r}")
    fields = line[1:-1].split("|")
    state, _, sub = fields[0].partition(":")
    if state not in STATES or (sub and not sub.isdigit()):
        raise ValueError(f"not a Grbl state: {fields[0]!r}")
    values: dict[str, Any] = {
        "mpos": None, "wpos": None, "wco": None, "feed": None, "spindle": None,
        "planner_free": None, "rx_free": None, "pins": "", "overrides": None, "line_number": None,
    }  # fmt: skip
    for item in fields[1:]:
        name, _, data = item.partition(":")
        if name in ("MPos", "WPos", "WCO"):
            values[name.lower()] = _numbers(data)
        elif name in ("FS", "F"):
            nums = data.split(",")
            values["feed"] = _number_or_none(nums[0])
            values["spindle"] = _number_or_none(nums[1]) if len(nums) > 1 else None
        elif name == "Bf":
            nums = data.split(",")
            values["planner_free"] = int(nums[0])
            values["rx_free"] = int(nums[1]) if len(nums) > 1 else None
        elif name == "Pn":
            values["pins"] = data
        elif name == "Ov":
            values["overrides"] = tuple(int(v) for v in data.split(","))
        elif name == "Ln":
            values["line_number"] = int(data)
        # A: (accessories) and unknown fields are ignored, as the documents ask
    return StatusReport(state=state, substate=int(sub) if sub else None, raw=line, **values)


def _numbers(text: str) -> tuple[float, ...]:
    values = text.split(",")
    if not 3 <= len(values) <= MAX_AXES or not all(_COORD.fullmatch(v) for v in values):
        raise ValueError(f"not a position: {text!r}")
    return tuple(float(v) for v in values)


def _number_or_none(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:  # e.g. "FS:,0" seen from real firmware (grbl/grbl#1825)
        return None


def classify(line: str) -> tuple[str, Any]:
    """Sort one line from Grbl into (kind, payload): ok, error, alarm, status, banner, msg, push,
    or ``garbled`` (the line itself) for one that does not read: a report, an error or an alarm
    with a byte dropped, doubled or flipped. Total: no line makes it raise."""
    if line == "ok":
        return "ok", None
    if line.startswith(("error:", "ALARM:")):
        code = line[6:]
        if not code.isdigit() or len(code) > 3:
            return "garbled", line
        return ("error" if line[0] == "e" else "alarm"), int(code)
    if line.startswith("<") or line.endswith(">"):
        try:
            return "status", parse_status(line)
        except (ValueError, IndexError):
            return "garbled", line
    if line.endswith(" for help]") and "'$'" in line and not line.startswith("["):
        return "banner", line
    if line.startswith("[MSG:") and line.endswith("]"):
        return "msg", line[5:-1]
    return "push", line  # [GC:], [VER:], $x=val, >startup:ok, [echo:], [HLP:] ...


def split_reports(text: str) -> list[str]:
    """A received line cut where a status report begins or ends: a report whose line ending was
    lost runs into the next line (``<Idle|...>ok``), and each part is read on its own."""
    parts = re.split(r"(?=<)|(?<=>)", text)
    return [p.strip() for p in parts if p.strip()]


WORD_DECIMALS = 3  # the decimals of a coordinate in the G-code blocks this driver sends


def machine_word(axis: AxisMap, value: float) -> float:
    """The machine coordinate sent for a dof value as Grbl reads it: the block's 3-decimal word
    (:func:`move_line`) parsed as the firmware's ``read_float`` does."""
    parsed = read_float(f"{axis.to_machine(value):.{WORD_DECIMALS}f}")
    assert parsed is not None  # a formatted number always has digits
    return parsed


def move_line(axes: Mapping[str, AxisMap], pose: Mapping[str, float]) -> str:
    """The G-code block for a move to ``pose`` in machine coordinates (G53), slowest axis' feed.

    G21 first: a startup block ($N) may have left the parser in inches.
    """
    words = []
    feeds = []
    for dof, value in pose.items():
        axis = axes[dof]
        words.append(f"{axis.axis}{machine_word(axis, value):.3f}")
        feeds.append(axis.feed_per_min)
    words.sort()
    return f"G21 G53 G1 {' '.join(words)} F{min(feeds):.0f}"


class GrblStage:
    """A GRBL 1.1 stage on an open serial port; positions in dof units (mm, degrees)."""

    def __init__(self, port: SerialLike, config: StageConfig, name: str | None = None) -> None:
        self.port = port
        self.config = config
        self.name = name or config.port
        self.banner: str | None = None
        self.state = "unknown"
        self.last_status: StatusReport | None = None
        self.messages: list[str] = []
        self.settings: dict[int, str] = {}
        self.steps_per_unit: dict[str, float] = {}  # axis letter -> $100..$102, read at connect
        self._wco: tuple[float, ...] | None = None  # last WCO reported since the last reset
        self._pending: deque[str] = deque()
        self._buffer = bytearray()
        self._alarm: int | None = None
        self._lost = False
        self.busy = False  # lines sent whose exchange did not finish (a move or $H may still run)
        self.garbled = 0  # lines that did not read (counted, logged at -v, skipped)
        self._garbled_run = 0  # ... in a row: MAX_GARBLED_IN_ROW of them are a device error
        self._lines: deque[str] = deque()  # parts of a received line not read yet

    # -- public -------------------------------------------------------------------------------

    def connect(self) -> str:
        """Wake the controller: soft reset, wait for the banner, read settings and state."""
        self._guard(self._connect)
        return self.state

    def status(self) -> StatusReport:
        """Ask for a status report (``?``) and return it."""
        return self._guard(self._query_status)

    def pose(self) -> Pose:
        """The current pose in dof units, from a fresh status report."""
        return self._guard(lambda: self._pose_of(self._steady_status()))

    def home(self) -> Pose:
        """Run the homing cycle (``$H``); only for rigs whose profile says they have switches."""
        if not self.config.homing:
            raise InputError(
                f"the rig profile says the stage on {self.name} has no homing switches",
                hint="set [stage] homing = true if it has them; otherwise position it and use 'tropha rig move'",
            )
        self._guard(lambda: self._command("$H", timeout_s=self.config.home_timeout_s))
        return self.pose()

    def unlock(self) -> str:
        """Clear an alarm lock (``$X``) without homing; the position may be wrong afterwards."""
        self._guard(lambda: self._command("$X", timeout_s=2.0))
        self.status()
        return self.state

    def move_to(self, pose: Mapping[str, float]) -> Pose:
        """Move to ``pose`` (dof -> value), wait until Idle at the target, return the pose reached."""
        moving = {dof: v for dof, v in pose.items() if dof in self.config.axes}
        check_pose(self.config, pose)  # soft limits, before anything is sent
        if not moving:
            return self.pose()
        if self.state == "Alarm":
            raise StageError(
                f"GRBL on {self.name} is in Alarm; it will not move",
                hint="run 'tropha rig home' (or 'tropha rig move --unlock' on a rig without switches)",
            )
        return self._guard(lambda: self._move(moving))

    def stop(self) -> str:
        """Stop motion: feed hold, wait for the hold to complete, soft reset. Returns the state."""
        if self._lost:
            return "unknown"
        self.busy = False
        try:
            self._write(RT_HOLD)
            self._await_hold(timeout_s=2.0)
            self._write(RT_RESET)  # always: it is also what aborts a homing cycle
            self._await_banner(timeout_s=2.0)
            self._query_status()
        except (StageError, OSError) as err:  # pyserial's SerialException is an OSError
            log.warning("could not stop the stage on %s cleanly: %s", self.name, err)
            self._lost = self._lost or isinstance(err, OSError)
            self.state = "unknown"  # no confirmed state after a failed stop
        return self.state

    # -- internals ----------------------------------------------------------------------------

    def _await_hold(self, timeout_s: float) -> None:
        """Wait until a feed hold has stopped the motion (a reset then keeps the position)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                report = self._query_status(timeout_s=0.5)
            except StageError:
                return  # no reports during homing (commands.md): only the reset stops it
            if report.state in ("Idle", "Alarm") or (
                report.state == "Hold" and report.substate == 0
            ):
                return
            time.sleep(0.01)

    def _guard(self, action: Any) -> Any:
        """Run an action; a port that fails underneath becomes a StageError with state unknown."""
        try:
            return action()
        except (StageError, InputError):
            raise
        except Exception as err:
            if not _is_port_error(err):
                raise
            self._lost = True
            self.state = "unknown"
            raise StageError(
                f"serial port {self.name} of the stage failed or vanished ({err}); stage state: unknown",
                hint="check the cable and power of the controller, then 'tropha rig status'",
            ) from err

    def _connect(self) -> None:
        self._write(RT_RESET)  # a known start; an Arduino also resets when the port opens
        self._await_banner(timeout_s=self.config.connect_timeout_s)
        version = _BANNER_VERSION.match(self.banner or "")
        if version and (int(version.group(1)), int(version.group(2))) < (1, 1):
            raise StageError(
                f"the controller on {self.name} is {self.banner!r}; tropha speaks the Grbl 1.1 protocol",
                hint="flash Grbl 1.1 (or grblHAL) onto the controller",
            )
        try:
            self._command("$$", timeout_s=2.0)
        except ControllerReset:
            # A board still booting when the port opened can act on our reset late, and
            # print a second banner; it is up now, so ask again once.
            self._command("$$", timeout_s=2.0)
        self._query_status()
        self._read_steps_per_unit()
        if self.settings.get(Setting.SOFT_LIMITS) == "1":
            self._check_travel()

    def _await_banner(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        retry_at = time.monotonic() + min(1.0, timeout_s / 2)
        self.banner = None
        while time.monotonic() < deadline:
            line = self._readline(min(0.05, max(deadline - time.monotonic(), 0.0)))
            if line is None:
                if self.banner is not None:
                    return  # the banner and its push messages are through
                if time.monotonic() > retry_at:
                    self._write(RT_RESET)  # a board still booting swallows the first reset
                    retry_at = deadline
                continue
            kind, payload = self._classify(line)
            if kind == "banner":
                self.banner = payload
                self._pending.clear()
                self._alarm = None
                self._wco = None  # a reset clears G92; the next report carries WCO again
            elif kind == "alarm":
                self._alarm = payload
            elif kind == "msg":
                self.messages.append(payload)
        if self.banner is None:
            raise StageError(
                f"no GRBL banner from {self.name} within {timeout_s:g} s",
                hint="is it a GRBL 1.1 controller, at the baud rate in the profile ([stage] baud)?",
            )

    def _read_steps_per_unit(self) -> None:
        """Note $100..$102 of the moved axes: a stepper stops on whole steps, not on the target."""
        self.steps_per_unit = {}
        for axis in self.config.axes.values():
            number = Setting.STEPS_PER_UNIT.of_axis(axis.axis)
            try:
                value = float(self.settings.get(number, ""))
            except ValueError:
                value = 0.0
            if value > 0:
                self.steps_per_unit[axis.axis] = value
                log.info(
                    "%s on %s moves in whole steps of %.4g %s ($%d=%s); an arrival within one "
                    "step of the target is accepted", axis.dof, axis.axis,
                    1 / value / abs(axis.scale), axis.unit(), number, self.settings[number],
                )  # fmt: skip
            else:
                log.warning(
                    "GRBL on %s reported no $%d (steps per unit of %s): arrivals of %s are "
                    "checked to %g controller units only", self.name, number, axis.axis,
                    axis.dof, REPORT_SLACK,
                )  # fmt: skip

    def steps_per_unit_text(self) -> str:
        """The controller's ``$100``..``$102`` as it printed them, for a results header."""
        numbers = [Setting.STEPS_PER_UNIT.of_axis(a) for a in AXES]
        return (
            " ".join(f"${n}={self.settings[n]}" for n in numbers if n in self.settings) or "unknown"
        )

    def step_size(self, dof: str) -> float | None:
        """One motor step of a dof's axis in dof units (mm, degrees), if the controller said."""
        axis = self.config.axes[dof]
        per_unit = self.steps_per_unit.get(axis.axis)
        return 1 / per_unit / abs(axis.scale) if per_unit else None

    def min_grid_step(self, dof: str) -> float | None:
        """The smallest grid step (dof units) whose values never share a motor step, if the
        controller said its steps per unit: one step plus a G-code word's last decimal (both
        ends of a step are rounded to it before Grbl rounds to steps), 1 % more, rounded up to
        three significant digits (0.115 deg for 8.889 steps per degree)."""
        step = self.step_size(dof)
        if step is None:
            return None
        least = (step + 10.0**-WORD_DECIMALS / abs(self.config.axes[dof].scale)) * 1.01
        digits = 2 - math.floor(math.log10(least))
        return math.ceil(least * 10.0**digits) / 10.0**digits

    def stop_at(self, dof: str, value: float) -> float | None:
        """Where a move to ``value`` (dof units) stops: on the whole motor step Grbl plans to
        (:func:`step_rounded` of the coordinate sent); None when the controller did not say its
        steps per unit."""
        axis = self.config.axes[dof]
        per_unit = self.steps_per_unit.get(axis.axis)
        if not per_unit:
            return None
        return axis.from_machine(step_rounded(machine_word(axis, value), per_unit))

    def _check_travel(self) -> None:
        for axis in self.config.axes.values():
            travel = float(self.settings.get(Setting.MAX_TRAVEL.of_axis(axis.axis), "0") or 0)
            ends = sorted((axis.to_machine(axis.min), axis.to_machine(axis.max)))
            if travel and (ends[0] < -travel - 1e-6 or ends[1] > 1e-6):
                log.warning(
                    "profile limits of %s map to %s..%s on %s, outside GRBL's soft-limit travel -%g..0",
                    axis.dof, ends[0], ends[1], axis.axis, travel,
                )  # fmt: skip

    def _pose_of(self, report: StatusReport) -> Pose:
        return self._pose_at(self._machine_of(report))

    def _machine_of(self, report: StatusReport) -> tuple[float, ...]:
        """Machine position of a report, polling for a WCO first if the report cannot give it."""
        if report.mpos is None and report.wco is None and self._wco is None:
            report = self._report_with_wco()
        return self._machine_position(report)

    def _pose_at(self, machine: tuple[float, ...]) -> Pose:
        pose: Pose = dict(self.config.fixed)
        for dof, axis in self.config.axes.items():
            pose[dof] = round(axis.from_machine(machine[AXES.index(axis.axis)]), 6)
        return pose

    def _report_with_wco(self) -> StatusReport:
        """Poll until a report carries WCO: a WPos report alone does not give the machine position."""
        for _ in range(WCO_REFRESH_MAX):
            report = self._query_status()
            if report.mpos is not None or report.wco is not None:
                return report
        raise StageError(
            f"GRBL on {self.name} reports WPos but sent no WCO in {WCO_REFRESH_MAX} status reports",
            hint="set $10=1 on the controller (report MPos)",
        )

    def _machine_position(self, report: StatusReport) -> tuple[float, ...]:
        """Machine position in mm from a report (WPos + WCO if need be; inches if $13=1)."""
        if report.wco is not None:
            self._wco = report.wco
        if report.mpos is not None:
            machine = report.mpos
        elif report.wpos is not None and self._wco is not None:  # MPos = WPos + WCO (interface.md)
            machine = tuple(w + o for w, o in zip(report.wpos, self._wco, strict=False))
        else:
            raise StageError(f"status report from {self.name} has no position: {report.raw}")
        if self.settings.get(Setting.REPORT_INCHES) == "1":  # positions and WCO in inches
            machine = tuple(v * MM_PER_INCH for v in machine)
        return machine

    def _steady_status(self) -> StatusReport:
        """A status report of a stage at rest that two reports in a row agree on.

        A report with a digit dropped or doubled can still read (``-12.345`` as ``-1.345``): at
        rest the position does not change, so it counts only once a second report repeats it.
        """
        previous = self._query_status()
        if previous.state in ("Run", "Jog", "Home"):
            return previous  # moving: no two reports need agree
        for _ in range(STEADY_TRIES):
            report = self._query_status()
            if (report.state, report.mpos, report.wpos) == (
                previous.state, previous.mpos, previous.wpos
            ):  # fmt: skip
                return report
            log.info("GRBL on %s: two reports disagree, asking again: %r, %r",
                     self.name, previous.raw, report.raw)  # fmt: skip
            previous = report
        raise StageError(
            f"GRBL on {self.name} sent {STEADY_TRIES + 1} status reports, no two in a row alike "
            f"(the last: {previous.raw!r}); stage state: {self.state}",
            hint="check the baud rate in the rig profile ([stage] baud) and the cable",
        )

    def _move(self, pose: Mapping[str, float]) -> Pose:
        line = move_line(self.config.axes, pose)
        self._stream([line, SYNC_LINE], timeout_s=self.config.move_timeout_s, what=line)
        report = self._steady_status()
        if report.state != "Idle":
            raise StageError(f"GRBL on {self.name} is {report.state} after {line!r}, not Idle")
        machine = self._machine_of(report)
        reached = self._pose_at(machine)
        for dof, target in pose.items():
            self._check_arrival(dof, target, machine[AXES.index(self.config.axes[dof].axis)], line)
        return reached

    def _check_arrival(self, dof: str, target: float, machine: float, line: str) -> None:
        """Accept a stop within one motor step of the target: Grbl plans to whole steps."""
        axis = self.config.axes[dof]
        sent = machine_word(axis, target)
        off = abs(machine - sent)
        if off <= REPORT_SLACK:
            return
        value = axis.from_machine(machine)
        number = Setting.STEPS_PER_UNIT.of_axis(axis.axis)
        per_unit = self.steps_per_unit.get(axis.axis)
        if per_unit is None:
            why = f"and the controller did not report ${number} (its steps per unit)"
        elif off <= 1 / per_unit + REPORT_SLACK:
            log.debug(
                "%s arrived at %.6g for %g, %.3g %s off: within one step (Grbl stops on the "
                "nearest whole step, here %.6g)", dof, value, target, off / abs(axis.scale),
                axis.unit(), self.stop_at(dof, target),
            )  # fmt: skip
            return
        else:
            step = 1 / per_unit / abs(axis.scale)
            why = f"more than one motor step ({step:.4g} {axis.unit()}, ${number}={self.settings[number]}) away"
        raise StageError(
            f"stage on {self.name} stopped at {dof} = {value:g}, not {target:g}, {why} ({line!r})",
            hint="check for lost steps or a stalled axis, and that [stage.axes] origin and scale "
            "match the controller's units; then 'tropha rig status'",
        )

    def _command(self, line: str, timeout_s: float) -> None:
        self._stream([line], timeout_s=timeout_s, what=line)

    def _stream(self, lines: list[str], timeout_s: float, what: str) -> None:
        """Send lines within the RX buffer (character counting), wait for every response."""
        deadline = time.monotonic() + timeout_s
        poll_s = 1.0 / self.config.status_poll_hz
        next_poll = time.monotonic() + poll_s
        queue = deque(lines)
        errors: list[tuple[str, int]] = []
        self._alarm = None
        self.busy = True
        while queue or self._pending:
            while (
                queue and sum(len(p) for p in self._pending) + len(queue[0]) + 1 <= RX_USABLE_BYTES
            ):
                text = queue.popleft()
                self._pending.append(text + "\n")
                self._write((text + "\n").encode("ascii"))
            now = time.monotonic()
            if now > deadline:
                raise StageError(
                    f"GRBL on {self.name} did not finish {what!r} within {timeout_s:g} s",
                    hint="raise [stage] move_timeout_s, or check that the stage is not stalled",
                )
            if now >= next_poll and not what.startswith("$"):
                self._write(RT_STATUS)  # keeps watch for Hold/Alarm while the move runs
                next_poll = now + poll_s
            line = self._readline(min(poll_s, max(deadline - now, 0.001)))
            if line is None:
                continue
            kind, payload = self._classify(line)
            if kind in ("ok", "error"):
                sent = self._pending.popleft().strip() if self._pending else "?"
                if kind == "error":
                    errors.append((sent, payload))
                    queue.clear()  # stop streaming at the first error (interface.md)
            else:
                self._push(kind, payload, what)
        self.busy = False
        if errors:
            sent, code = errors[0]
            raise StageError(
                f"GRBL on {self.name} answered {describe_error(code)} to {sent!r}; stage state: {self.state}",
                hint=_ERROR_HINTS.get(code),
            )

    def _push(self, kind: str, payload: Any, what: str) -> None:
        if kind == "status":
            self._note_status(payload)
            if payload.state in ("Hold", "Door"):  # we never hold mid-stream: someone else did
                raise StageError(
                    f"GRBL on {self.name} went into {self.state} during {what!r} (a feed hold "
                    f"button or the safety door); stage state: {self.state}",
                    hint="check the rig, then 'tropha rig status'; a sweep goes on with --resume",
                )
        elif kind == "alarm":
            self._alarm = payload
            self.state = "Alarm"
            self._pending.clear()
            raise StageError(
                f"GRBL on {self.name} raised {describe_alarm(payload)} during {what!r}; stage state: Alarm",
                hint="find the cause, then 'tropha rig home' before measuring again",
            )
        elif kind == "banner":
            self.banner = payload
            self._pending.clear()
            self._wco = None
            raise ControllerReset(
                f"GRBL on {self.name} reset itself during {what!r}; stage state: unknown"
            )
        elif kind == "msg":
            self.messages.append(payload)
        elif kind == "push" and payload.startswith("$") and "=" in payload:
            key, _, value = payload[1:].partition("=")
            if key.isdigit():
                self.settings[int(key)] = value

    def _note_status(self, report: StatusReport) -> None:
        self.last_status = report
        self.state = (
            report.state if report.substate is None else f"{report.state}:{report.substate}"
        )
        if report.wco is not None:
            self._wco = report.wco

    def _query_status(self, timeout_s: float = 1.0) -> StatusReport:
        self._write(RT_STATUS)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            line = self._readline(max(deadline - time.monotonic(), 0.0))
            if line is None:
                continue
            kind, payload = self._classify(line)
            if kind == "status":
                self._note_status(payload)
                return payload  # type: ignore[no-any-return]
            if kind == "garbled":
                self._write(RT_STATUS)  # that may have been the report: ask again
            elif kind == "alarm":
                self._alarm = payload
                self.state = "Alarm"
            elif kind == "msg":
                self.messages.append(payload)
            elif kind in ("ok", "error") and self._pending:
                self._pending.popleft()
        if self._alarm is not None:
            # Grbl ignores '?' after a critical alarm until reset (interface.md)
            self.state = "Alarm"
            return StatusReport(
                "Alarm", None, None, None, None, None, None, None, None, "", None, None, ""
            )
        raise StageError(
            f"no status report from GRBL on {self.name} within {timeout_s:g} s; stage state: unknown",
            hint="check the port and baud rate in the rig profile",
        )

    def _write(self, data: bytes) -> None:
        self.port.write(data)

    def _classify(self, line: str) -> tuple[str, Any]:
        """``classify``, counting the lines that do not read; too many in a row is an error."""
        kind, payload = classify(line)
        if kind != "garbled":
            self._garbled_run = 0
            return kind, payload
        self.garbled += 1
        self._garbled_run += 1
        log.info("GRBL on %s sent a line that does not read, skipped: %r", self.name, line)
        if self._garbled_run >= MAX_GARBLED_IN_ROW:
            raise StageError(
                f"GRBL on {self.name} sent {self._garbled_run} lines in a row that do not read "
                f"(the last: {line!r}); stage state: {self.state}",
                hint="check the baud rate in the rig profile ([stage] baud), the cable and its "
                "grounding; then 'tropha rig status'",
            )
        return kind, payload

    def _readline(self, timeout_s: float) -> str | None:
        """One line without its CR LF, or None if none arrived within the timeout."""
        deadline = time.monotonic() + timeout_s
        while True:
            if self._lines:
                return self._lines.popleft()
            end = self._buffer.find(b"\n")
            if end >= 0:
                raw = bytes(self._buffer[:end])
                del self._buffer[: end + 1]
                text = raw.decode("ascii", "replace").strip()
                self._lines.extend(split_reports(text))
                continue  # the blank line Grbl prints before its banner gives no part
            waiting = self.port.in_waiting
            chunk = self.port.read(max(waiting, 1))
            if chunk:
                self._buffer += chunk
                continue
            if time.monotonic() >= deadline:
                return None


MAX_GARBLED_IN_ROW = 8  # lines in a row that do not read: not noise, a wrong baud rate or cable
STEADY_TRIES = 8  # reports asked for, at rest, until two in a row agree


def _is_port_error(err: BaseException) -> bool:
    """Whether an exception means the serial port itself failed (pyserial's errors are OSErrors)."""
    return isinstance(err, OSError)


@contextmanager
def open_stage(config: StageConfig, port_url: str | None = None) -> Iterator[GrblStage]:
    """Open the serial port, connect to GRBL; on the way out stop any motion that is still going."""
    url = port_url or config.port
    with open_serial(url, config.baud, what="stage port") as port:
        stage = GrblStage(port, config, name=url)
        try:
            stage.connect()
            yield stage
        finally:  # also after Ctrl-C in the middle of a move or homing cycle
            if stage.busy or stage.state.startswith(("Run", "Jog", "Hold", "Home")):
                stage.stop()
