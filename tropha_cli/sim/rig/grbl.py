"""A GRBL 1.1 protocol core: states, planned motion with feed rate and acceleration, alarms.

Pure: bytes in, bytes out, time advanced explicitly (``advance(dt_s)``); no threads, no I/O.
A pty adapter (``tropha_cli.sim.pty``) serves it to the real serial driver. Behaviour follows the
Grbl v1.1h interface documents (``doc/markdown/interface.md``, ``commands.md``):
``ok``/``error:N`` per line, realtime ``?`` ``!`` ``~`` 0x18, ``ALARM:N``, soft limits in
machine coordinates (0 .. -max travel, as after homing), the 128-byte RX buffer, 16 planner blocks.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

VERSION = "1.1h"
BANNER = f"Grbl {VERSION} ['$' for help]"
RX_BUFFER_BYTES = 128  # serial RX buffer (interface.md, character-counting protocol)
PLANNER_BLOCKS = 16  # look-ahead planner buffer (interface.md)
MAX_LINE_CHARS = 80  # LINE_BUFFER_SIZE in Grbl's config; longer lines give error:11
AXES = "XYZ"

# Status report refresh counts (interface.md, "Work Coordinate Offset" / "Override Values").
WCO_REFRESH_BUSY, WCO_REFRESH_IDLE = 10, 30
OV_REFRESH_BUSY, OV_REFRESH_IDLE = 10, 20

# Realtime command bytes (commands.md).
RT_STATUS, RT_HOLD, RT_RESUME, RT_RESET = b"?"[0], b"!"[0], b"~"[0], 0x18


@dataclass
class GrblSettings:
    """The ``$`` settings the simulator honours; defaults as a small rig with homing switches."""

    status_mask: int = 1  # $10: bit 0 = MPos (else WPos), bit 1 = Bf field
    soft_limits: bool = True  # $20
    homing: bool = True  # $22 (boot in Alarm until $H or $X)
    homing_pulloff_mm: float = 1.0  # $27
    homing_seek_mm_min: float = 500.0  # $25
    max_rate_mm_min: tuple[float, float, float] = (3000.0, 3000.0, 3000.0)  # $110..$112
    accel_mm_s2: tuple[float, float, float] = (500.0, 500.0, 500.0)  # $120..$122
    max_travel_mm: tuple[float, float, float] = (100.0, 200.0, 50.0)  # $130..$132
    work_offset_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)  # G54 offset, reported as WCO

    def as_lines(self) -> list[str]:
        """The ``$$`` printout, one ``$x=val`` per line (settings.md numbering)."""
        rows: list[tuple[int, str]] = [
            (0, "10"),
            (1, "25"),
            (10, str(self.status_mask)),
            (11, "0.010"),
            (12, "0.002"),
            (13, "0"),
            (20, str(int(self.soft_limits))),
            (21, "0"),
            (22, str(int(self.homing))),
            (23, "0"),
            (24, "25.000"),
            (25, f"{self.homing_seek_mm_min:.3f}"),
            (26, "250"),
            (27, f"{self.homing_pulloff_mm:.3f}"),
        ]
        for base, values in (
            (110, self.max_rate_mm_min),
            (120, self.accel_mm_s2),
            (130, self.max_travel_mm),
        ):
            rows += [(base + i, f"{v:.3f}") for i, v in enumerate(values)]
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
    """One planned straight motion in machine coordinates."""

    start: tuple[float, float, float]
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

    def __post_init__(self) -> None:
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
            if byte == RT_STATUS:
                self._status_pending = True
            elif byte == RT_HOLD:
                self._feed_hold()
            elif byte == RT_RESUME:
                self._resume()
            elif byte == RT_RESET:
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
        self._critical = code in (1, 2)
        self._out.append(f"ALARM:{code}")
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
            self._out.append(self._status_report())
        self._status_pending = False
        text = "".join(f"{line}\r\n" for line in self._out)
        self._out.clear()
        return text.encode("ascii")

    def _boot_messages(self) -> None:
        self._out.append("")
        self._out.append(BANNER)
        if self._state == "Alarm":
            self._out.append("[MSG:'$H'|'$X' to unlock]")

    def _status_report(self) -> str:
        busy = self._state not in ("Idle", "Alarm")
        if self.settings.status_mask & 1:
            pos = "MPos:" + _fmt3(self.position)
        else:
            pos = "WPos:" + _fmt3(self.work_position)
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
            self._out.append(f"error:{code}")
            return
        if len(line) > MAX_LINE_CHARS:
            self._out.append("error:11")
            return
        if not line:
            self._out.append("ok")  # empty line: valid, answered, for syncing (interface.md)
            return
        if line.startswith("$"):
            self._system_command(line)
            return
        if self._state == "Alarm":
            self._out.append("error:9")
            return
        result = self._gcode(line)
        if result is None:
            return  # an alarm was thrown, or a dwell answers when it ends
        self._out.append("ok" if result == 0 else f"error:{result}")

    def _system_command(self, line: str) -> None:
        idle_like = self._state in ("Idle", "Alarm")
        if line == "$":
            self._out.append(
                "[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]"
            )
        elif line == "$$":
            if not idle_like:
                self._out.append("error:8")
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
                self._out.append("error:5")
                return
            if not idle_like:
                self._out.append("error:8")
                return
            self._start_homing()
            return  # "ok" when the cycle completes
        elif line == "$C":
            if self._check_mode:  # leaving check mode resets Grbl (commands.md, $C)
                self._out += ["[MSG:Disabled]", "ok"]
                self._soft_reset()
                return
            if self._state != "Idle":
                self._out.append("error:8")
                return
            self._check_mode = True
            self._state = "Check"
            self._out.append("[MSG:Enabled]")
        elif line.startswith("$J="):
            if self._state not in ("Idle", "Jog"):
                self._out.append("error:9" if self._state == "Alarm" else "error:8")
                return
            code = self._gcode(line[3:], jog=True)
            self._out.append("ok" if code == 0 else f"error:{code}")
            return
        elif "=" in line and line[1:].split("=")[0].isdigit():
            if not idle_like:
                self._out.append("error:8")
                return
            self._out.append("ok" if self._set_setting(line) else "error:3")
            return
        else:
            self._out.append("error:3")
            return
        self._out.append("ok")

    def _set_setting(self, line: str) -> bool:
        key, _, value = line[1:].partition("=")
        try:
            num, val = int(key), float(value)
        except ValueError:
            return False
        s = self.settings
        if num == 10:
            s.status_mask = int(val)
        elif num == 20:
            s.soft_limits = bool(val)
        elif num == 22:
            s.homing = bool(val)
        elif num == 27:
            s.homing_pulloff_mm = val
        elif 110 <= num <= 112 or 120 <= num <= 122 or 130 <= num <= 132:
            name = {11: "max_rate_mm_min", 12: "accel_mm_s2", 13: "max_travel_mm"}[num // 10]
            values = list(getattr(s, name))
            values[num % 10] = val
            setattr(s, name, tuple(values))
        return True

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
                    return 25
                seen.add(letter)
            if letter == "G":
                if value in (0, 1):
                    if jog:
                        return 16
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
                    return 20
            elif letter == "M":
                if value not in (3, 4, 5, 7, 8, 9) or jog:
                    return 20
            elif letter in AXES:
                axes[letter] = value
            elif letter == "F":
                m["feed_mm_min"] = value * (25.4 if m["inches"] else 1.0)
            elif letter == "P":
                pass
            elif letter == "S" or letter == "N":
                pass
            else:
                return 20
        if jog and ("F" not in seen or not axes):
            return 16
        if dwell:
            p_s = dict(words).get("P")
            if p_s is None:
                return 28
            if p_s < 0:
                return 4
            self._modal = m
            last = self._planner[-1].target if self._planner else self._pos3()
            self._planner.append(_Block(last, last, 0.0, dwell_s=p_s))
            self._run_planner()
            return None  # the planner prints "ok" when the dwell ends
        if not axes:
            self._modal = m
            return 0
        if m["motion"] == 1 and m["feed_mm_min"] <= 0 and not jog:
            return 22
        scale = 25.4 if m["inches"] else 1.0
        start = self._planner[-1].target if self._planner else self._pos3()
        wco = (0.0, 0.0, 0.0) if machine_coords else self.settings.work_offset_mm
        target = list(start)
        for i, axis in enumerate(AXES):
            if axis in axes:
                value = axes[axis] * scale
                target[i] = value + wco[i] if m["absolute"] or machine_coords else start[i] + value
        if self.settings.soft_limits and not self._within_travel(target):
            if jog:
                return 15
            self._modal = m
            self._soft_limit_alarm()
            return None
        self._modal = m
        if self._check_mode:
            return 0
        if jog:
            feed = m["feed_mm_min"]
        elif m["motion"] == 0:
            feed = math.inf
        else:
            feed = m["feed_mm_min"]
        self._planner.append(_Block(start, (target[0], target[1], target[2]), feed))
        if self._state == "Idle":
            self._state = "Jog" if jog else "Run"
        self._start_block()
        return 0

    def _pos3(self) -> tuple[float, float, float]:
        return (self.position[0], self.position[1], self.position[2])

    def _within_travel(self, target: list[float]) -> bool:
        return all(-t <= p <= 0.0 for p, t in zip(target, self.settings.max_travel_mm, strict=True))

    def _soft_limit_alarm(self) -> None:
        self._stop_motion_now()
        self._state = "Alarm"
        self._critical = True
        self._out.append("ALARM:2")
        self._out.append("[MSG:Reset to continue]")

    def _start_homing(self) -> None:
        self._state = "Home"
        off = -self.settings.homing_pulloff_mm  # each axis ends pulled off its switch ($27)
        target = (off, off, off)
        block = _Block(self._pos3(), target, self.settings.homing_seek_mm_min, homing=True)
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
            self.moving_s += profile.t_end_s - profile.t0_s
            if block.homing:
                self._state = "Idle"
                self._wco_count = 0
                self._out.append("ok")
        if self._state in ("Run", "Jog"):
            self._state = "Idle"

    def _place(self, block: _Block, s_mm: float) -> None:
        length = block.length_mm
        f = 1.0 if length == 0 else min(s_mm / length, 1.0)
        for i in range(3):
            self.position[i] = block.start[i] + f * (block.target[i] - block.start[i])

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
            self._out.append("ALARM:6" if self._state == "Home" else "ALARM:3")
        self._state = "Alarm" if (moving or alarm_before) else "Idle"
        self._boot_messages()


def _fmt3(values: tuple[float, ...] | list[float]) -> str:
    return ",".join(f"{v:.3f}" for v in values)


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
            return [], 1
        j = i + 1
        while j < len(line) and (line[j].isdigit() or line[j] in ".-+"):
            j += 1
        try:
            value = float(line[i + 1 : j])
        except ValueError:
            return [], 2
        words.append((letter, value))
        i = j
    return words, 0
