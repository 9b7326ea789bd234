"""A GRBL 1.1 protocol core: states, planned motion with feed rate and acceleration, alarms.

Pure: bytes in, bytes out, time advanced explicitly (``advance(dt_s)``); no threads, no I/O.
A pty adapter (``tropha_cli.sim.pty``) serves it to the real serial driver. Behaviour follows the
Grbl v1.1h interface documents (``doc/markdown/interface.md``, ``commands.md``):
``ok``/``error:N`` per line, realtime ``?`` ``!`` ``~`` 0x18, ``ALARM:N``, soft limits in
machine coordinates (0 .. -max travel, as after homing), the 128-byte RX buffer, 16 planner blocks.
Positions are whole motor steps (``$100``..``$102``): every target is rounded to the nearest step
as the firmware's planner does (``tropha_cli.protocols.grbl.target_steps``), a move stops
there, and reports print that step's position as ``printFloat`` does.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass, field

from tropha_cli.protocols.grbl import (
    AXES,
    COORD_DECIMALS_MM,
    CRITICAL_ALARMS,
    LINE_BUFFER_CHARS,
    PLANNER_BLOCKS,
    RT_HOLD,
    RT_RESET,
    RT_RESUME,
    RT_STATUS,
    RX_BUFFER_BYTES,
    SETTING_DECIMALS,
    GrblAlarm,
    GrblError,
    Setting,
    alarm_line,
    error_line,
    float32,
    format_float,
    read_float,
    steps_to_position,
    target_steps,
)

VERSION = "1.1h"
BANNER = f"Grbl {VERSION} ['$' for help]"
MAX_STEP_RATE_HZ = 30_000  # config.h: $100 x $110 above it is error:12
# A small rig like rigs/sim.toml's: lead screws of 8 mm per turn with 3200 microsteps per turn
# on X (lateral) and Z (gap), and a direct-drive rotary table on Y (yaw, degrees as Grbl's
# "mm") with 3200 microsteps per turn = 8.889 steps per degree, as a user would type it.
DEFAULT_STEPS_PER_UNIT = (400.0, 8.889, 400.0)

# Status report refresh counts (interface.md, "Work Coordinate Offset" / "Override Values").
WCO_REFRESH_BUSY, WCO_REFRESH_IDLE = 10, 30
OV_REFRESH_BUSY, OV_REFRESH_IDLE = 10, 20


@dataclass
class GrblSettings:
    """The ``$`` settings the simulator honours; defaults as a small rig with homing switches."""

    status_mask: int = 1  # $10: bit 0 = MPos (else WPos), bit 1 = Bf field
    soft_limits: bool = True  # $20
    homing: bool = True  # $22 (boot in Alarm until $H or $X)
    homing_pulloff_mm: float = 1.0  # $27
    homing_seek_mm_min: float = 500.0  # $25
    steps_per_mm: tuple[float, float, float] = DEFAULT_STEPS_PER_UNIT  # $100..$102
    max_rate_mm_min: tuple[float, float, float] = (3000.0, 3000.0, 3000.0)  # $110..$112
    accel_mm_s2: tuple[float, float, float] = (500.0, 500.0, 500.0)  # $120..$122
    max_travel_mm: tuple[float, float, float] = (100.0, 200.0, 50.0)  # $130..$132
    work_offset_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)  # G54 offset, reported as WCO

    def as_lines(self) -> list[str]:
        """The ``$$`` printout, one ``$x=val`` per line (settings.md numbering)."""

        def num(value: float) -> str:
            return format_float(value, SETTING_DECIMALS)

        rows: list[tuple[int, str]] = [
            (0, "10"),
            (1, "25"),
            (Setting.STATUS_REPORT_MASK, str(self.status_mask)),
            (11, "0.010"),
            (12, "0.002"),
            (Setting.REPORT_INCHES, "0"),
            (Setting.SOFT_LIMITS, str(int(self.soft_limits))),
            (Setting.HARD_LIMITS, "0"),
            (Setting.HOMING, str(int(self.homing))),
            (23, "0"),
            (24, "25.000"),
            (Setting.HOMING_SEEK_RATE, num(self.homing_seek_mm_min)),
            (26, "250"),
            (Setting.HOMING_PULLOFF, num(self.homing_pulloff_mm)),
        ]
        for base, values in (
            (Setting.STEPS_PER_UNIT, self.steps_per_mm),
            (Setting.MAX_RATE, self.max_rate_mm_min),
            (Setting.ACCELERATION, self.accel_mm_s2),
            (Setting.MAX_TRAVEL, self.max_travel_mm),
        ):
            rows += [(base + i, num(v)) for i, v in enumerate(values)]
        return [f"${k}={v}" for k, v in rows]


@dataclass
class _Profile:
    """Distance along a block against time: a trapezoid from rest, or a stop from speed."""

    t0_s: float
    s0_mm: float
    v0_mm_s: float
    length_mm: float  # distance this profile covers
    v_max_mm_s: float
    accel_mm_s2: float

    def __post_init__(self) -> None:
        a, v, d = self.accel_mm_s2, self.v_max_mm_s, self.length_mm
        if self.v0_mm_s > 0:  # decelerate to a stop (feed hold)
            self.t_acc = 0.0
            self.t_cruise = 0.0
            self.v_peak = self.v0_mm_s
            self.t_dec = self.v0_mm_s / a
        else:
            v_peak = min(v, math.sqrt(max(d, 0.0) * a))
            self.v_peak = v_peak
            self.t_acc = self.t_dec = v_peak / a if a > 0 else 0.0
            cruise_mm = d - v_peak * self.t_acc
            self.t_cruise = cruise_mm / v_peak if v_peak > 0 else 0.0
        self.t_end_s = self.t0_s + self.t_acc + self.t_cruise + self.t_dec

    def at(self, t_s: float) -> tuple[float, float]:
        """(distance from the block start in mm, speed in mm/s) at time ``t_s``."""
        a, vp = self.accel_mm_s2, self.v_peak
        tau = min(max(t_s - self.t0_s, 0.0), self.t_end_s - self.t0_s)
        if tau < self.t_acc:
            return self.s0_mm + 0.5 * a * tau * tau, a * tau
        s = self.s0_mm + 0.5 * a * self.t_acc**2
        tau -= self.t_acc
        if tau < self.t_cruise:
            return s + vp * tau, vp
        s += vp * self.t_cruise
        tau = min(tau - self.t_cruise, self.t_dec)
        return s + vp * tau - 0.5 * a * tau * tau, max(vp - a * tau, 0.0)


@dataclass
class _Block:
    """One planned straight motion in machine coordinates, between whole steps."""

    start_steps: tuple[int, int, int]
    target_steps: tuple[int, int, int]
    start: tuple[float, float, float]  # mm, the positions of those steps
    target: tuple[float, float, float]
    feed_mm_min: float
    homing: bool = False
    dwell_s: float | None = None  # a G4 dwell: waits for the planner, then this long, then "ok"
    done_s: float | None = None
    profile: _Profile | None = None
    s_mm: float = 0.0

    @property
    def length_mm(self) -> float:
        return math.dist(self.start, self.target)


@dataclass
class GrblSim:
    """GRBL 1.1 protocol core. ``feed`` bytes from the host, ``advance`` time; both return output."""

    settings: GrblSettings = field(default_factory=GrblSettings)
    position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # machine, mm
    # The share of status reports sent with one byte dropped, doubled or bit-flipped, as a real
    # UART does (reports carry no checksum; seen on Grbl 1.1h: "<Run|MPos:-2.836,,5.124,...>").
    # Only reports: they are long and sent unasked while a move runs; ok / error are not hit.
    line_noise: float = 0.0
    noise_seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 <= self.line_noise <= 1.0:
            raise ValueError(f"line_noise must be in 0..1, not {self.line_noise}")
        self._noise = random.Random(self.noise_seed)
        self.corrupted = 0  # reports sent damaged
        self.position[:] = self._positions(self._steps_of(self.position))  # Grbl counts steps
        self._gc_position = list(self.position)  # the parser's position: targets as given
        self.now_s = 0.0
        self.moving_s = 0.0  # machine time spent in completed motion (benchmarks subtract it)
        self._rx = bytearray()
        self._out: list[str] = []
        self._planner: deque[_Block] = deque()
        self._state = "Alarm" if self.settings.homing else "Idle"
        self._critical = False  # hard/soft limit alarm: only a reset helps
        self._hold = False  # feed hold requested
        self._forced_error: int | None = None
        self._armed_alarm: int | None = None
        self._status_pending = False
        self._wco_count = 0
        self._ov_count = 1
        self._modal = {"motion": 0, "absolute": True, "inches": False, "feed_mm_min": 0.0}
        self._check_mode = False
        self._boot_messages()

    # -- host side ----------------------------------------------------------------------------

    def feed(self, data: bytes) -> bytes:
        """Take bytes from the host (realtime bytes act at once, others fill the RX buffer)."""
        for byte in data:
            if byte == RT_STATUS[0]:
                self._status_pending = True
            elif byte == RT_HOLD[0]:
                self._feed_hold()
            elif byte == RT_RESUME[0]:
                self._resume()
            elif byte == RT_RESET[0]:
                self._soft_reset()
            elif byte >= 0x80:
                pass  # override commands: accepted, overrides stay at 100 %
            elif len(self._rx) < RX_BUFFER_BYTES - 1:
                self._rx.append(byte)
            # else: a full RX buffer drops the byte, like the firmware's ring buffer
        self._process_lines()
        return self._drain()

    def advance(self, dt_s: float) -> bytes:
        """Let ``dt_s`` seconds of machine time pass; returns what Grbl printed meanwhile."""
        self.now_s += max(dt_s, 0.0)
        self._run_planner()
        self._process_lines()
        return self._drain()

    # -- fault injection for tests and benchmarks ---------------------------------------------

    def inject_alarm(self, code: int) -> None:
        """Throw ``ALARM:code`` now (e.g. 1 = hard limit): motion stops, position is kept as is.

        The output goes with the next ``advance`` or ``feed``, so a pty adapter sends it.
        """
        self._throw_alarm(code)

    def _throw_alarm(self, code: int) -> None:
        self._stop_motion_now()
        self._state = "Alarm"
        self._critical = code in CRITICAL_ALARMS
        self._out.append(alarm_line(code))
        if self._critical:
            self._out.append("[MSG:Reset to continue]")

    def arm_alarm(self, code: int) -> None:
        """Throw ``ALARM:code`` halfway through the next motion block (a switch hit mid-move)."""
        self._armed_alarm = code

    def inject_error(self, code: int) -> None:
        """Answer the next line with ``error:code`` instead of executing it."""
        self._forced_error = code

    # -- read-only views ----------------------------------------------------------------------

    @property
    def state(self) -> str:
        """The machine state word as in a status report (``Idle``, ``Run``, ``Hold:0`` ...)."""
        return self._state

    @property
    def work_position(self) -> tuple[float, float, float]:
        """Work position (MPos - WCO) in mm."""
        wco = self.settings.work_offset_mm
        return (
            self.position[0] - wco[0],
            self.position[1] - wco[1],
            self.position[2] - wco[2],
        )

    # -- internals ----------------------------------------------------------------------------

    def _drain(self) -> bytes:
        if self._status_pending and not self._state.startswith("Home") and not self._critical:
            report = self._status_report()
            if self.line_noise and self._noise.random() < self.line_noise:
                report = self._damaged(report)
            self._out.append(report)
        self._status_pending = False
        text = "".join(f"{line}\r\n" for line in self._out)
        self._out.clear()
        return text.encode("ascii")

    def _damaged(self, line: str) -> str:
        """``line`` with one byte dropped, doubled or one bit flipped (a printable result)."""
        self.corrupted += 1
        data = bytearray(line.encode("ascii"))
        at = self._noise.randrange(len(data))
        how = self._noise.choice(("drop", "double", "flip"))
        if how == "drop":
            del data[at]
        elif how == "double":
            data.insert(at, data[at])
        else:
            flipped = data[at] ^ (1 << self._noise.randrange(7))
            data[at] = flipped if 0x20 <= flipped < 0x7F else ord("#")  # no new line ends
        return data.decode("ascii")

    def _boot_messages(self) -> None:
        self._out.append("")
        self._out.append(BANNER)
        if self._state == "Alarm":
            self._out.append("[MSG:'$H'|'$X' to unlock]")

    def _status_report(self) -> str:
        busy = self._state not in ("Idle", "Alarm")
        if self.settings.status_mask & 1:
            pos = "MPos:" + _fmt3(self.position)
        else:  # WPos = MPos - WCO, in the firmware's single precision (report.c)
            pos = "WPos:" + _fmt3([float32(v) for v in self.work_position])
        fields = [self._state, pos]
        if self.settings.status_mask & 2:
            planner_free = PLANNER_BLOCKS - 1 - len(self._planner)
            fields.append(f"Bf:{max(planner_free, 0)},{RX_BUFFER_BYTES - 1 - len(self._rx)}")
        fields.append(f"FS:{self._speed_mm_min():.0f},0")
        if self._wco_count <= 0:
            fields.append("WCO:" + _fmt3(self.settings.work_offset_mm))
            self._wco_count = WCO_REFRESH_BUSY if busy else WCO_REFRESH_IDLE
        elif self._ov_count <= 0:
            fields.append("Ov:100,100,100")
            self._ov_count = OV_REFRESH_BUSY if busy else OV_REFRESH_IDLE
        self._wco_count -= 1
        self._ov_count -= 1
        return "<" + "|".join(fields) + ">"

    def _speed_mm_min(self) -> float:
        block = self._planner[0] if self._planner else None
        if block is None or block.profile is None:
            return 0.0
        return block.profile.at(self.now_s)[1] * 60.0

    def _process_lines(self) -> None:
        while not self._critical:
            end = _line_end(self._rx)
            if end < 0:
                return
            if self._blocked():
                return
            raw = bytes(self._rx[:end]).decode("ascii", "replace")
            del self._rx[: end + 1]
            self._execute_line(raw)

    def _blocked(self) -> bool:
        """Whether Grbl would wait before parsing the next line (planner full or a dwell)."""
        if len(self._planner) >= PLANNER_BLOCKS or self._state == "Home":
            return True  # homing and a full planner hold the parser (the host sees no "ok")
        return any(b.dwell_s is not None for b in self._planner)

    def _execute_line(self, raw: str) -> None:
        line = _strip(raw)
        if self._forced_error is not None:
            code, self._forced_error = self._forced_error, None
            self._out.append(error_line(code))
            return
        if len(line) > LINE_BUFFER_CHARS:
            self._out.append(error_line(GrblError.OVERFLOW))
            return
        if not line:
            self._out.append("ok")  # empty line: valid, answered, for syncing (interface.md)
            return
        if line.startswith("$"):
            self._system_command(line)
            return
        if self._state == "Alarm":
            self._out.append(error_line(GrblError.SYSTEM_GC_LOCK))
            return
        result = self._gcode(line)
        if result is None:
            return  # an alarm was thrown, or a dwell answers when it ends
        self._out.append(_response(result))

    def _system_command(self, line: str) -> None:
        idle_like = self._state in ("Idle", "Alarm")
        not_idle = error_line(GrblError.IDLE_ERROR)
        if line == "$":
            self._out.append(
                "[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]"
            )
        elif line == "$$":
            if not idle_like:
                self._out.append(not_idle)
                return
            self._out.extend(self.settings.as_lines())
        elif line == "$G":
            m = self._modal
            units = "G20" if m["inches"] else "G21"
            dist = "G90" if m["absolute"] else "G91"
            self._out.append(
                f"[GC:G{m['motion']} G54 G17 {units} {dist} G94 M5 M9 T0 F{m['feed_mm_min']:.0f} S0]"
            )
        elif line == "$I":
            self._out.append(f"[VER:{VERSION}.20190825:]")
            self._out.append(f"[OPT:V,{PLANNER_BLOCKS - 1},{RX_BUFFER_BYTES}]")
        elif line == "$X":
            if self._state == "Alarm":
                self._out.append("[MSG:Caution: Unlocked]")
                self._state = "Idle"
        elif line == "$H":
            if not self.settings.homing:
                self._out.append(error_line(GrblError.SETTING_DISABLED))
                return
            if not idle_like:
                self._out.append(not_idle)
                return
            self._start_homing()
            return  # "ok" when the cycle completes
        elif line == "$C":
            if self._check_mode:  # leaving check mode resets Grbl (commands.md, $C)
                self._out += ["[MSG:Disabled]", "ok"]
                self._soft_reset()
                return
            if self._state != "Idle":
                self._out.append(not_idle)
                return
            self._check_mode = True
            self._state = "Check"
            self._out.append("[MSG:Enabled]")
        elif line.startswith("$J="):
            if self._state not in ("Idle", "Jog"):
                locked = self._state == "Alarm"
                self._out.append(error_line(GrblError.SYSTEM_GC_LOCK) if locked else not_idle)
                return
            code = self._gcode(line[3:], jog=True)
            self._out.append(_response(code or 0))
            return
        elif "=" in line and line[1:].split("=")[0].isdigit():
            if not idle_like:
                self._out.append(not_idle)
                return
            self._out.append(_response(self._set_setting(line)))
            return
        else:
            self._out.append(error_line(GrblError.INVALID_STATEMENT))
            return
        self._out.append("ok")

    def _set_setting(self, line: str) -> int:
        """Store ``$N=value``; returns 0 or the error code (settings.c, settings_store_global_setting)."""
        key, _, text = line[1:].partition("=")
        parsed = read_float(text)  # system.c reads the value with read_float too
        if not key.isdigit() or parsed is None or not _is_number(text):
            return GrblError.BAD_NUMBER_FORMAT
        num, val = int(key), parsed
        if val < 0:
            return GrblError.NEGATIVE_VALUE
        s = self.settings
        axis = num % 10
        if num == Setting.STATUS_REPORT_MASK:
            s.status_mask = int(val)
        elif num == Setting.SOFT_LIMITS:
            s.soft_limits = bool(val)
        elif num == Setting.HOMING:
            s.homing = bool(val)
        elif num == Setting.HOMING_PULLOFF:
            s.homing_pulloff_mm = val
        elif Setting.STEPS_PER_UNIT <= num <= Setting.STEPS_PER_UNIT + 2:
            if val == 0 or val * s.max_rate_mm_min[axis] > MAX_STEP_RATE_HZ * 60:
                # Grbl takes a zero (and divides by it later); the simulator refuses it
                return GrblError.MAX_STEP_RATE_EXCEEDED if val else GrblError.NEGATIVE_VALUE
            steps = self._steps_of(self.position)  # the firmware counts steps: they stay
            s.steps_per_mm = _with(s.steps_per_mm, axis, val)
            self.position[:] = self._positions(steps)
        elif Setting.MAX_RATE <= num <= Setting.MAX_RATE + 2:
            if val * s.steps_per_mm[axis] > MAX_STEP_RATE_HZ * 60:
                return GrblError.MAX_STEP_RATE_EXCEEDED
            s.max_rate_mm_min = _with(s.max_rate_mm_min, axis, val)
        elif Setting.ACCELERATION <= num <= Setting.ACCELERATION + 2:
            s.accel_mm_s2 = _with(s.accel_mm_s2, axis, val)
        elif Setting.MAX_TRAVEL <= num <= Setting.MAX_TRAVEL + 2:
            s.max_travel_mm = _with(s.max_travel_mm, axis, val)
        return 0

    def _gcode(self, line: str, jog: bool = False) -> int | None:
        """Parse and plan one block; returns 0, an error code, or None when an alarm was thrown."""
        words, code = _words(line)
        if code:
            return code
        m = dict(self._modal)
        machine_coords = False
        dwell = False
        axes: dict[str, float] = {}
        seen: set[str] = set()
        for letter, value in words:
            if letter in AXES or letter in "FP":
                if letter in seen:
                    return GrblError.GCODE_WORD_REPEATED
                seen.add(letter)
            if letter == "G":
                if value in (0, 1):
                    if jog:
                        return GrblError.INVALID_JOG_COMMAND
                    m["motion"] = int(value)
                elif value == 4:
                    dwell = True
                elif value == 20 or value == 21:
                    m["inches"] = value == 20
                elif value == 90 or value == 91:
                    m["absolute"] = value == 90
                elif value == 53:
                    machine_coords = True
                elif value in (17, 54, 94):
                    pass
                else:
                    return GrblError.GCODE_UNSUPPORTED_COMMAND
            elif letter == "M":
                if value not in (3, 4, 5, 7, 8, 9) or jog:
                    return GrblError.GCODE_UNSUPPORTED_COMMAND
            elif letter in AXES:
                axes[letter] = value
            elif letter == "F":
                m["feed_mm_min"] = value * (25.4 if m["inches"] else 1.0)
            elif letter == "P":
                pass
            elif letter == "S" or letter == "N":
                pass
            else:
                return GrblError.GCODE_UNSUPPORTED_COMMAND
        if jog and ("F" not in seen or not axes):
            return GrblError.INVALID_JOG_COMMAND
        if dwell:
            p_s = dict(words).get("P")
            if p_s is None:
                return GrblError.GCODE_VALUE_WORD_MISSING
            if p_s < 0:
                return GrblError.NEGATIVE_VALUE
            self._modal = m
            here = self._plan_steps()
            self._planner.append(self._block(here, here, 0.0, dwell_s=p_s))
            self._run_planner()
            return None  # the planner prints "ok" when the dwell ends
        if not axes:
            self._modal = m
            return 0
        if m["motion"] == 1 and m["feed_mm_min"] <= 0 and not jog:
            return GrblError.GCODE_UNDEFINED_FEED_RATE
        scale = 25.4 if m["inches"] else 1.0
        start = self._gc_position  # relative moves add to the parser's position, not the steps'
        wco = (0.0, 0.0, 0.0) if machine_coords else self.settings.work_offset_mm
        target = list(start)
        for i, axis in enumerate(AXES):
            if axis in axes:
                value = axes[axis] * scale
                absolute = m["absolute"] or machine_coords
                target[i] = float32(value + wco[i] if absolute else start[i] + value)
        # soft limits and travel are checked on the target as given, before step rounding
        if self.settings.soft_limits and not self._within_travel(target):
            if jog:
                return GrblError.TRAVEL_EXCEEDED
            self._modal = m
            self._soft_limit_alarm()
            return None
        self._modal = m
        self._gc_position = target
        if self._check_mode:
            return 0
        if jog:
            feed = m["feed_mm_min"]
        elif m["motion"] == 0:
            feed = math.inf
        else:
            feed = m["feed_mm_min"]
        here, goal = self._plan_steps(), self._steps_of(target)
        if goal == here:
            return 0  # under one step: planner.c drops the empty block, nothing moves
        self._planner.append(self._block(here, goal, feed))
        if self._state == "Idle":
            self._state = "Jog" if jog else "Run"
        self._start_block()
        return 0

    def _steps_of(self, machine_mm: list[float] | tuple[float, ...]) -> tuple[int, int, int]:
        """The whole steps a machine position is planned to (planner.c), per axis."""
        spm = self.settings.steps_per_mm
        return (
            target_steps(machine_mm[0], spm[0]),
            target_steps(machine_mm[1], spm[1]),
            target_steps(machine_mm[2], spm[2]),
        )

    def _positions(self, steps: tuple[int, int, int]) -> list[float]:
        """Machine positions (mm) of step counts, as the firmware converts them."""
        return [
            steps_to_position(n, spm)
            for n, spm in zip(steps, self.settings.steps_per_mm, strict=True)
        ]

    def _plan_steps(self) -> tuple[int, int, int]:
        """Where the planner's last block ends (pl.position), or the steppers are if it is empty."""
        return self._planner[-1].target_steps if self._planner else self._steps_of(self.position)

    def _block(
        self,
        start: tuple[int, int, int],
        target: tuple[int, int, int],
        feed: float,
        homing: bool = False,
        dwell_s: float | None = None,
    ) -> _Block:
        a, b = self._positions(start), self._positions(target)
        return _Block(
            start,
            target,
            (a[0], a[1], a[2]),
            (b[0], b[1], b[2]),
            feed,
            homing=homing,
            dwell_s=dwell_s,
        )

    def _within_travel(self, target: list[float]) -> bool:
        return all(-t <= p <= 0.0 for p, t in zip(target, self.settings.max_travel_mm, strict=True))

    def _soft_limit_alarm(self) -> None:
        self._stop_motion_now()
        self._state = "Alarm"
        self._critical = True
        self._out.append(alarm_line(GrblAlarm.SOFT_LIMIT))
        self._out.append("[MSG:Reset to continue]")

    def _start_homing(self) -> None:
        self._state = "Home"
        # each axis ends pulled off its switch: lround(-$27 * steps per mm) (limits.c)
        off = -self.settings.homing_pulloff_mm
        target = self._steps_of([off, off, off])
        here = self._steps_of(self.position)
        block = self._block(here, target, self.settings.homing_seek_mm_min, homing=True)
        self._planner.append(block)
        self._start_block()

    def _start_block(self) -> None:
        block = self._planner[0] if self._planner else None
        if block is None or block.profile is not None or self._hold or block.dwell_s is not None:
            return
        v, a = self._limits(block)
        block.profile = _Profile(self.now_s, block.s_mm, 0.0, block.length_mm - block.s_mm, v, a)

    def _limits(self, block: _Block) -> tuple[float, float]:
        """Speed (mm/s) and acceleration (mm/s^2) along the block, within every axis' limits."""
        length = block.length_mm or 1.0
        v = block.feed_mm_min / 60.0
        a = math.inf
        for i in range(3):
            share = abs(block.target[i] - block.start[i]) / length
            if share > 1e-12:
                v = min(v, self.settings.max_rate_mm_min[i] / 60.0 / share)
                a = min(a, self.settings.accel_mm_s2[i] / share)
        if math.isinf(a):
            a = min(self.settings.accel_mm_s2)
        if math.isinf(v):
            v = max(self.settings.max_rate_mm_min) / 60.0
        return v, a

    def _run_planner(self) -> None:
        while self._planner:
            block = self._planner[0]
            if block.dwell_s is not None:
                if block.done_s is None:
                    block.done_s = self.now_s + block.dwell_s
                if self.now_s < block.done_s:
                    return
                self._planner.popleft()
                self._out.append("ok")
                continue
            if block.profile is None:
                self._start_block()
                if block.profile is None:
                    return  # held
            profile = block.profile
            assert profile is not None
            if (
                self._armed_alarm is not None
                and not block.homing
                and self.now_s >= 0.5 * (profile.t0_s + profile.t_end_s)
            ):
                self._place(block, profile.at(self.now_s)[0])
                code, self._armed_alarm = self._armed_alarm, None
                self._throw_alarm(code)
                return
            s, _ = profile.at(self.now_s)
            self._place(block, s)
            if self.now_s < profile.t_end_s:
                return
            if self._hold:
                block.profile = None  # stopped inside the block; resume plans the rest
                block.s_mm = s
                self._state = "Hold:0"
                return
            self._planner.popleft()
            self.position[:] = block.target  # the block's last step, whatever the float sums say
            self.moving_s += profile.t_end_s - profile.t0_s
            if block.homing:
                self._state = "Idle"
                self._wco_count = 0
                self._gc_position = list(self.position)  # gc_sync_position after homing
                self._out.append("ok")
        if self._state in ("Run", "Jog"):
            self._state = "Idle"

    def _place(self, block: _Block, s_mm: float) -> None:
        """Put the steppers ``s_mm`` along the block, on the last whole step they made."""
        length = block.length_mm
        f = 1.0 if length == 0 else min(s_mm / length, 1.0)
        done = tuple(
            a + int(f * (b - a))  # toward the start: a step is made or not
            for a, b in zip(block.start_steps, block.target_steps, strict=True)
        )
        self.position[:] = self._positions((done[0], done[1], done[2]))

    def _feed_hold(self) -> None:
        if self._state == "Idle":
            self._hold = True
            self._state = "Hold:0"
            return
        if self._state not in ("Run", "Jog") or self._hold:
            return
        self._hold = True
        block = self._planner[0] if self._planner else None
        if block is None or block.profile is None:
            self._state = "Hold:0"
            return
        s, v = block.profile.at(self.now_s)
        if self._state == "Jog":
            self._planner.clear()  # a hold cancels a jog and flushes the remaining jog motions
            self._gc_position = list(self.position)  # gc_sync_position after a jog cancel
            self._hold = False
            self._state = "Idle"
            return
        self._state = "Hold:1"
        _, a = self._limits(block)
        block.profile = _Profile(self.now_s, s, v, 0.0, v, a) if v > 0 else None
        block.s_mm = s
        if block.profile is None:
            self._state = "Hold:0"

    def _resume(self) -> None:
        if self._state != "Hold:0":
            return
        self._hold = False
        self._state = "Run" if self._planner else "Idle"
        self._start_block()

    def _stop_motion_now(self) -> None:
        self._planner.clear()
        self._rx.clear()
        self._hold = False
        self._gc_position = list(self.position)  # the parser starts again where the steps are

    def _soft_reset(self) -> None:
        # A reset after a completed hold keeps the position; during motion it may lose steps.
        moving = self._state in ("Run", "Jog", "Home", "Hold:1")
        alarm_before = self._state == "Alarm"
        self._stop_motion_now()
        self._critical = False
        self._check_mode = False
        self._forced_error = None
        self._status_pending = False
        self._wco_count = 0
        self._ov_count = 1
        self._modal = {"motion": 0, "absolute": True, "inches": False, "feed_mm_min": 0.0}
        if moving:  # homing cycle reset: ALARM:6; else reset while in motion: position may be lost
            homing = self._state == "Home"
            self._out.append(
                alarm_line(GrblAlarm.HOMING_FAIL_RESET if homing else GrblAlarm.ABORT_CYCLE)
            )
        self._state = "Alarm" if (moving or alarm_before) else "Idle"
        self._boot_messages()


def _fmt3(values: tuple[float, ...] | list[float]) -> str:
    return ",".join(format_float(v, COORD_DECIMALS_MM) for v in values)


def _response(code: int) -> str:
    """``ok`` for 0, else the error line."""
    return "ok" if code == 0 else error_line(code)


def _with(
    values: tuple[float, float, float], index: int, value: float
) -> tuple[float, float, float]:
    """A copy of a per-axis triple with one axis changed."""
    out = [values[0], values[1], values[2]]
    out[index] = value
    return (out[0], out[1], out[2])


def _line_end(buffer: bytearray) -> int:
    """Index of the first line terminator (Grbl ends a line at either CR or LF)."""
    ends = [i for i in (buffer.find(b"\n"), buffer.find(b"\r")) if i >= 0]
    return min(ends) if ends else -1


def _strip(raw: str) -> str:
    """Grbl's pre-parser: drop spaces, comments and control characters, upper-case letters."""
    out: list[str] = []
    depth = 0
    for ch in raw:
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth = max(depth - 1, 0)
        elif ch == ";" and depth == 0:
            break
        elif depth == 0 and ch > " ":
            out.append(ch.upper())
    return "".join(out)


def _words(line: str) -> tuple[list[tuple[str, float]], int]:
    """Split a block into (letter, value) words, or return a Grbl error code."""
    words: list[tuple[str, float]] = []
    i = 0
    while i < len(line):
        letter = line[i]
        if not letter.isalpha():
            return [], GrblError.EXPECTED_COMMAND_LETTER
        j = i + 1
        while j < len(line) and (line[j].isdigit() or line[j] in ".-+"):
            j += 1
        text = line[i + 1 : j]
        value = read_float(text)
        if value is None or not _is_number(text):
            return [], GrblError.BAD_NUMBER_FORMAT
        words.append((letter, value))  # the value as the firmware's read_float has it
        i = j
    return words, 0


def _is_number(text: str) -> bool:
    """Whether a word's characters are one number (``1.2.3`` and ``--5`` are not)."""
    try:
        float(text)
    except ValueError:
        return False
    return True
