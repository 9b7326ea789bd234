"""A simulated iRobot Create 2: the Open Interface byte for byte, over a differential-drive model.

Pure bytes in / bytes out (``feed``) plus simulated time (``advance``), so it runs in-process
or behind ``tropha_cli.sim.pty.PtyServer`` on a real pty. It hears the modes (Start, Safe,
Full, Stop, Reset with its banner), Drive and Drive Direct, Sensors, Query List, Stream (a
frame every 15 ms of simulated time) and Pause/Resume, and it drops from Safe to Passive where
the firmware does (p.7): a cliff while driving forwards (or backwards with a tight turn), a wheel
drop, a charger plugged in. The wheels follow their commands with a finite acceleration; the
encoder counters count wheel turns (wrapping at 65536) while the true pose moves by the wheel
travel minus a seeded slip, so odometry drifts from the truth as on the floor. Like the real
robot it has no command timeout: a Drive lasts until replaced.

Faults for tests: bumps, wheel drops, cliffs, a corrupted stream byte, silence, a mode drop.
Two adapters serve the core: ``tropha_cli.sim.pty.PtyServer`` (a real pty, real time) and
:class:`LockstepPort` below (in-process, simulated time driven by the reader).
Page numbers "p.N" refer to the Create 2 Open Interface Specification (2016-08-10).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from tropha_cli.geometry.transforms import Pose2D, wrap_angle
from tropha_cli.protocols import create2_oi as oi

STEP_S = 0.001  # integration step of the wheel model
WHEEL_ACCEL_MM_S2 = 2000.0  # the firmware's own speed ramp: a few tens of ms to full speed
STOP_RAMP_S = oi.MAX_WHEEL_MM_S / WHEEL_ACCEL_MM_S2  # the longest a stop takes to stand still
TIGHT_TURN_MM = 300  # p.7 says "backward with a tight turn", not how tight: our choice
BATTERY_MV = 16000
BATTERY_CAPACITY_MAH = 2696
IDLE_CURRENT_MA = -180
MOTOR_MA_PER_MM_S = -1.5  # drive current grows with speed (rough figure; only the sign matters)
# The text a Roomba 600 prints after Reset, bootloader lines first; some units omit the
# firmware line.
BOOT_LINES = (
    "bl-start",
    "STR730",
    "bootloader id: #x47186549 82ECCFFF",
    "bootloader info rev: #xF000",
    "bootloader rev: #x0001",
    "2007-05-14-1715-L   ",
)
FIRMWARE_LINES = (
    "Roomba by iRobot!",
    "str730",
    "2012-03-22-1509-L   ",
    "r3_robot/tags/release-3.2.6:4975 CLEAN",
    "bootloader id: 4718 6549 82EC CFFF",
    "assembly: 3.3",
    "revision: 0",
    "flash version: 10",
    "flash info crc passed: 1",
    "battery-current-zero 252",
)
BOOT_PAUSE_S = (
    0.4  # after Reset: bootloader lines at once, the rest after this pause; deaf meanwhile
)
# Data bytes after each opcode the simulator hears; n-prefixed lists are handled apart.
_DATA_BYTES = {oi.START: 0, oi.BAUD: 1, oi.SAFE: 0, oi.FULL: 0, oi.STOP: 0, oi.RESET: 0,
               oi.SEEK_DOCK: 0, oi.DRIVE: 4, oi.DRIVE_DIRECT: 4, oi.SENSORS: 1,
               oi.PAUSE_RESUME: 1, 133: 0, 134: 0, 135: 0, 136: 0, 138: 1, 139: 3, 144: 3,
               146: 4, 147: 1, 162: 4, 163: 4, 164: 4}  # fmt: skip


@dataclass(frozen=True)
class DriveRecord:
    """One wheel command the simulator heard: when (simulated s) and the wheel speeds (mm/s)."""

    t_s: float
    right_mm_s: int
    left_mm_s: int


class Create2Sim:
    """The Open Interface of one Create 2; ``feed`` takes host bytes, ``advance`` lets time pass.

    ``firmware_line=False`` models units whose banner has only the bootloader lines;
    ``mode_offset=1`` the Wi-Fi units that report packet 35 one too high.
    """

    def __init__(
        self,
        seed: int = 0,
        slip_frac: float = 0.01,
        geometry: oi.WheelGeometry | None = None,
        firmware_line: bool = True,
        mode_offset: int = 0,
        encoder_start: tuple[int, int] = (0, 0),
        signals: Mapping[int, int] | None = None,
    ) -> None:
        self.geometry = geometry or oi.WheelGeometry()
        self.firmware_line = firmware_line
        self.mode_offset = mode_offset
        self._rng = np.random.default_rng(seed)
        # Each wheel slips by its own seeded fraction (worn tread, floor), plus a little noise.
        self.slip = tuple(float(abs(self._rng.normal(0.0, slip_frac))) for _ in range(2))
        self.slip_noise = slip_frac / 4
        self.signals = dict(signals or {})  # constant values of other packets (signals ...)
        self.t_s = 0.0
        self.mode = oi.MODE_OFF
        self.x_m = self.y_m = self.theta_rad = 0.0
        self.requested = (0, 0)  # right, left, mm/s: the last Drive / Drive Direct
        self.radius_mm = oi.RADIUS_STRAIGHT  # of the last Drive (for the Safe-mode cliff rule)
        self.speed = [0.0, 0.0]  # right, left actual wheel speed, mm/s
        self.counts = [float(encoder_start[1]), float(encoder_start[0])]  # right, left
        self.bumps_drops = 0
        self.cliffs = [False, False, False, False]
        self.charging_sources = 0
        self.light_bumper = 0
        self.stream_ids: tuple[int, ...] = ()
        self.paused = False
        self.silent_until_s = -1.0
        self.silent_forever = False
        self._corrupt_frames = 0
        self._next_frame_s = 0.0
        self._in = bytearray()
        self._out = bytearray()
        self.frames_sent = 0
        self.drives: deque[DriveRecord] = deque(maxlen=100_000)
        self.commands: deque[bytes] = deque(maxlen=100_000)  # every command heard, whole
        self.fault_streamed_s: float | None = None  # when a frame first carried an injected fault
        self._fault_pending = False
        self.mode_drops: list[tuple[float, str]] = []  # (when, why) the robot left Safe by itself
        self._booting_until_s = -1.0
        self._banner_rest = b""

    # -- the ByteDevice interface --------------------------------------------------------------

    def feed(self, data: bytes) -> bytes:
        """Take bytes from the host; return what the robot answers at once."""
        self._in += data
        self._process()
        return self._drain()

    def advance(self, dt_s: float) -> bytes:
        """Let ``dt_s`` seconds of simulated time pass; return the stream frames sent meanwhile."""
        end = self.t_s + max(0.0, dt_s)
        while self.t_s < end - 1e-12:
            step = min(STEP_S, end - self.t_s)
            if self.streaming and self._next_frame_s <= end:
                step = min(step, max(0.0, self._next_frame_s - self.t_s))
            self._integrate(step)
            self.t_s += step
            if self._banner_rest and self.t_s >= self._booting_until_s:
                self._out += self._banner_rest
                self._banner_rest = b""
            if self.streaming and self.t_s >= self._next_frame_s - 1e-12:
                self._emit_frame()
                self._next_frame_s += oi.STREAM_PERIOD_S
        return self._drain()

    # -- what tests look at and inject ---------------------------------------------------------

    @property
    def streaming(self) -> bool:
        """Whether stream frames go out (a stream asked for, not paused, robot not Off)."""
        return bool(self.stream_ids) and not self.paused and self.mode != oi.MODE_OFF

    @property
    def pose(self) -> Pose2D:
        """The true pose on the floor (odometry frame at power-on)."""
        return Pose2D(self.x_m, self.y_m, wrap_angle(self.theta_rad))

    @property
    def heading_rad(self) -> float:
        """The true heading, not wrapped."""
        return self.theta_rad

    @property
    def wheels_stopped(self) -> bool:
        """Whether both wheels stand still and no motion is commanded."""
        return self.requested == (0, 0) and self.speed == [0.0, 0.0]

    def encoder(self, wheel: str) -> int:
        """The raw counter of ``wheel`` ('left' or 'right') as packets 43 / 44 report it."""
        value = self.counts[1] if wheel == "left" else self.counts[0]
        return int(math.floor(value)) % oi.ENCODER_MODULO

    def inject_bump(self, side: str = "both") -> None:
        """Press a bumper: 'left', 'right' or 'both' (packet 7)."""
        self.bumps_drops |= _sides(side, oi.BUMP_LEFT, oi.BUMP_RIGHT)
        self._fault_pending = True

    def inject_wheel_drop(self, side: str = "both") -> None:
        """Drop a wheel: 'left', 'right' or 'both' (packet 7)."""
        self.bumps_drops |= _sides(side, oi.DROP_LEFT, oi.DROP_RIGHT)
        self._fault_pending = True

    def inject_cliff(self, packet_id: int = 10) -> None:
        """A cliff under sensor ``packet_id`` (9 left, 10 front left, 11 front right, 12 right)."""
        self.cliffs[oi.CLIFF_PACKETS.index(packet_id)] = True
        self._fault_pending = True

    def plug_charger(self, home_base: bool = True) -> None:
        """A powered charger appears (packet 34); Safe mode drops to Passive."""
        self.charging_sources = 2 if home_base else 1

    def clear_faults(self) -> None:
        """Release bumpers, put wheels down, no cliffs."""
        self.bumps_drops = 0
        self.cliffs = [False, False, False, False]

    def corrupt_next_frames(self, count: int = 1) -> None:
        """Flip one data byte in each of the next ``count`` stream frames."""
        self._corrupt_frames += count

    def go_silent(self, seconds: float | None = None) -> None:
        """Send nothing for ``seconds`` of simulated time (``None``: until :meth:`speak`)."""
        if seconds is None:
            self.silent_forever = True
        else:
            self.silent_until_s = self.t_s + seconds

    def speak(self) -> None:
        """End a silence."""
        self.silent_forever = False
        self.silent_until_s = -1.0

    def drop_mode(self, mode: int = oi.MODE_PASSIVE, why: str = "injected") -> None:
        """Fall out of Safe / Full into ``mode``, stopping the motors as the firmware does."""
        self._set_mode(mode)
        self.mode_drops.append((self.t_s, why))
        self._fault_pending = True

    def first_stop_after(self, t_s: float) -> float | None:
        """When the first all-zero wheel command came at or after ``t_s`` (simulated s)."""
        for rec in self.drives:
            if rec.t_s >= t_s and rec.right_mm_s == 0 and rec.left_mm_s == 0:
                return rec.t_s
        return None

    def last_motion_command(self) -> DriveRecord | None:
        """The last wheel command that asked for motion."""
        for rec in reversed(self.drives):
            if rec.right_mm_s or rec.left_mm_s:
                return rec
        return None

    # -- internals -----------------------------------------------------------------------------

    def values(self) -> dict[int, int]:
        """Every packet's current raw value."""
        current = MOTOR_MA_PER_MM_S * (abs(self.speed[0]) + abs(self.speed[1])) + IDLE_CURRENT_MA
        v = dict.fromkeys(oi.PACKETS, 0)
        v.update(self.signals)
        v.update({
            7: self.bumps_drops, 9: int(self.cliffs[0]), 10: int(self.cliffs[1]),
            11: int(self.cliffs[2]), 12: int(self.cliffs[3]), 21: 0, 22: BATTERY_MV,
            23: int(current), 24: 25, 25: 2100, 26: BATTERY_CAPACITY_MAH, 34: self.charging_sources,
            35: self.mode + self.mode_offset, 38: len(self.stream_ids),
            41: self.requested[0], 42: self.requested[1],
            43: self.encoder("left"), 44: self.encoder("right"), 45: self.light_bumper,
            58: int(any(self.speed)),
        })  # fmt: skip
        return v

    def _drain(self) -> bytes:
        if self.silent_forever or self.t_s < self.silent_until_s:
            self._out.clear()
            return b""
        out = bytes(self._out)
        self._out.clear()
        return out

    def _emit_frame(self) -> None:
        if self.silent_forever or self.t_s < self.silent_until_s:
            return
        frame = bytearray(oi.encode_frame(self.stream_ids, self.values()))
        if self._corrupt_frames:
            self._corrupt_frames -= 1
            index = 3 + int(self._rng.integers(0, len(frame) - 4))  # a data or id byte
            frame[index] ^= 0x5A
        self._out += frame
        self.frames_sent += 1
        if self._fault_pending and self.fault_streamed_s is None:
            self.fault_streamed_s = self.t_s
        self._fault_pending = False

    def _set_mode(self, mode: int) -> None:
        if mode in (oi.MODE_OFF, oi.MODE_PASSIVE):
            self.requested = (0, 0)  # leaving Safe / Full stops the motors
        if mode == oi.MODE_OFF:
            self.stream_ids = ()
        self.mode = mode

    def _process(self) -> None:
        buf = self._in
        while buf:
            op = buf[0]
            if op in (oi.STREAM, oi.QUERY_LIST):
                if len(buf) < 2 or len(buf) < 2 + buf[1]:
                    return  # the robot waits for the rest (p.8)
                count = 2 + buf[1]
            elif op in _DATA_BYTES:
                count = 1 + _DATA_BYTES[op]
                if len(buf) < count:
                    return
            else:
                del buf[:1]  # not an opcode: the robot ignores it
                continue
            command = bytes(buf[:count])
            del buf[:count]
            self._execute(command)

    def _execute(self, cmd: bytes) -> None:
        self.commands.append(cmd)
        op = cmd[0]
        if self.t_s < self._booting_until_s:
            return  # still booting after a Reset: deaf
        if self.mode == oi.MODE_OFF and op not in (oi.START, oi.RESET):
            return  # in Off only Start is heard (p.7)
        if op == oi.START:
            self._set_mode(oi.MODE_PASSIVE)
        elif op == oi.SAFE:
            self._set_mode(oi.MODE_SAFE)
        elif op == oi.FULL:
            self._set_mode(oi.MODE_FULL)
        elif op == oi.STOP:
            self._set_mode(oi.MODE_OFF)
        elif op == oi.RESET:
            self._reset()
        elif op == oi.SEEK_DOCK:
            self._set_mode(oi.MODE_PASSIVE)
        elif op in (oi.DRIVE, oi.DRIVE_DIRECT):
            a, b = (int.from_bytes(cmd[i : i + 2], "big", signed=True) for i in (1, 3))
            if op == oi.DRIVE_DIRECT and a == b == 0:
                self.drives.append(DriveRecord(self.t_s, 0, 0))  # a stop, heard in any mode
            if self.mode in (oi.MODE_SAFE, oi.MODE_FULL):
                self._drive(a, b) if op == oi.DRIVE else self._wheels(a, b, oi.RADIUS_STRAIGHT)
        elif op == oi.SENSORS:
            if cmd[1] in oi.PACKETS:
                self._out += oi.encode_values([cmd[1]], self.values())
        elif op == oi.QUERY_LIST:
            asked = [i for i in cmd[2:] if i in oi.PACKETS]
            self._out += oi.encode_values(asked, self.values())
        elif op == oi.STREAM:
            ids = tuple(i for i in cmd[2:] if i in oi.PACKETS)
            self.stream_ids = ids
            self.paused = False
            self._next_frame_s = self.t_s + oi.STREAM_PERIOD_S
        elif op == oi.PAUSE_RESUME:
            was = self.streaming
            self.paused = cmd[1] == 0
            if self.streaming and not was:
                self._next_frame_s = self.t_s + oi.STREAM_PERIOD_S

    def _drive(self, velocity: int, radius: int) -> None:
        v = max(-oi.MAX_WHEEL_MM_S, min(oi.MAX_WHEEL_MM_S, velocity))
        half = self.geometry.wheel_base_mm / 2
        if radius in (-32768, oi.RADIUS_STRAIGHT):
            right = left = v
        elif radius == oi.RADIUS_SPIN_CCW:
            right, left = v, -v
        elif radius == oi.RADIUS_SPIN_CW:
            right, left = -v, v
        else:
            r = max(-oi.MAX_RADIUS_MM, min(oi.MAX_RADIUS_MM, radius))
            right, left = round(v * (r + half) / r), round(v * (r - half) / r)
        self._wheels(right, left, radius)

    def _wheels(self, right: int, left: int, radius: int) -> None:
        clamp = oi.clamp_speed
        self.requested = (clamp(right), clamp(left))
        self.radius_mm = radius
        if self.requested != (0, 0):
            self.drives.append(DriveRecord(self.t_s, *self.requested))

    def _reset(self) -> None:
        self._set_mode(oi.MODE_OFF)
        self.stream_ids = ()
        self.counts = [0.0, 0.0]
        rest = FIRMWARE_LINES if self.firmware_line else FIRMWARE_LINES[-1:]
        self._out += "".join(f"{line}\r\n" for line in BOOT_LINES).encode("ascii")
        self._banner_rest = "".join(f"{line}\r\n" for line in rest).encode("ascii")
        self._booting_until_s = self.t_s + BOOT_PAUSE_S

    def _safe_mode_checks(self) -> None:
        """Safe mode's own protections (p.7): stop the motors and fall back to Passive."""
        if self.mode != oi.MODE_SAFE:
            return
        right, left = self.requested
        forward = right + left > 0
        moving = right != 0 or left != 0
        tight = (
            self.radius_mm not in (-32768, oi.RADIUS_STRAIGHT)
            and abs(self.radius_mm) < TIGHT_TURN_MM
        )
        spinning = moving and right * left < 0
        why = None
        if self.bumps_drops & (oi.DROP_LEFT | oi.DROP_RIGHT):
            why = "wheel drop"
        elif any(self.cliffs) and moving and (forward or tight or spinning):
            why = "cliff"
        elif self.charging_sources:
            why = "charger"
        if why is not None:
            self.drop_mode(oi.MODE_PASSIVE, why)

    def _integrate(self, dt: float) -> None:
        self._safe_mode_checks()
        if dt <= 0.0:
            return
        for i, target in enumerate(self.requested):
            dv = target - self.speed[i]
            limit = WHEEL_ACCEL_MM_S2 * dt
            self.speed[i] = target if abs(dv) <= limit else self.speed[i] + math.copysign(limit, dv)
        if self.speed == [0.0, 0.0]:
            return
        per_count_mm = self.geometry.m_per_count * 1000.0
        travel = []
        for i in range(2):
            wheel_mm = self.speed[i] * dt
            self.counts[i] += wheel_mm / per_count_mm
            slip = self.slip[i] + float(self._rng.normal(0.0, self.slip_noise))
            travel.append(wheel_mm * (1.0 - min(max(slip, 0.0), 0.5)) / 1000.0)
        dr, dl = travel
        self.x_m, self.y_m, self.theta_rad = oi.diff_drive_step(
            self.x_m, self.y_m, self.theta_rad, dl, dr, self.geometry.wheel_base_m
        )


def _sides(side: str, left_bit: int, right_bit: int) -> int:
    bits = {"left": left_bit, "right": right_bit, "both": left_bit | right_bit}
    if side not in bits:
        raise ValueError(f"side must be left, right or both, not {side!r}")
    return bits[side]


def frames_of(sim: Create2Sim, ids: Sequence[int], seconds: float) -> list[dict[int, int]]:
    """Stream ``ids`` for ``seconds`` of simulated time and parse what comes (for tests)."""
    parser = oi.StreamParser(ids)
    sim.feed(oi.stream(ids))
    return parser.feed(sim.advance(seconds))


class LockstepPort:
    """An in-process serial double wired to a simulator core; reads are what let time pass.

    Each read that finds nothing waiting advances the core by ``step_s`` of simulated time
    (and sleeps ``step_s / time_scale``, so the host's clocks still run), so the simulated time
    between a frame and the driver's answer to it counts the driver's reads, not the host's
    scheduling: reaction times measured this way do not depend on the machine's load.
    """

    def __init__(self, device: Create2Sim, step_s: float = 0.001, time_scale: float = 1.0) -> None:
        self.device = device
        self.step_s = step_s
        self.sleep_s = step_s / time_scale
        self.timeout: float | None = step_s
        self.lock = threading.Lock()  # held while the core runs; take it to touch the core
        self._out = bytearray()
        self.is_open = True

    @property
    def in_waiting(self) -> int:
        """Bytes the simulator sent that were not read yet."""
        return len(self._out)

    def write(self, data: bytes) -> int:
        """Feed the simulator at its current time."""
        with self.lock:
            self._out += self.device.feed(bytes(data))
        return len(data)

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` bytes; when none is waiting, one step of simulated time first."""
        with self.lock:
            if not self._out:
                self._out += self.device.advance(self.step_s)
            out = bytes(self._out[:size])
            del self._out[:size]
        if not out:
            time.sleep(self.sleep_s)
        return out

    def reset_input_buffer(self) -> None:
        """Drop what was not read."""
        with self.lock:
            self._out.clear()

    def close(self) -> None:
        """Nothing to release; kept for the serial interface."""
        self.is_open = False
