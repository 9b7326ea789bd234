"""The iRobot Create 2 Open Interface: opcodes, the sensor packet table, command and frame bytes.

Pure (no I/O, no clock), shared by the driver (``tropha_cli.hw.create2``) and the simulator
(``tropha_cli.sim.world.create2``) so that both speak exactly one byte format. Page numbers
"p.N" refer to iRobot's "Create 2 Open Interface Specification based on the Roomba 600"
(2016-08-10).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

# Opcodes (OI spec, "Open Interface Command Reference").
RESET = 7
START = 128
BAUD = 129
SAFE = 131
FULL = 132
SEEK_DOCK = 143
DRIVE = 137
DRIVE_DIRECT = 145
SENSORS = 142
QUERY_LIST = 149
STREAM = 148
PAUSE_RESUME = 150
STOP = 173

# OI modes as packet 35 reports them (p.7).
MODE_OFF, MODE_PASSIVE, MODE_SAFE, MODE_FULL = 0, 1, 2, 3
MODE_NAMES = {MODE_OFF: "Off", MODE_PASSIVE: "Passive", MODE_SAFE: "Safe", MODE_FULL: "Full"}

STREAM_HEADER = 19  # p.21
STREAM_PERIOD_S = 0.015  # a frame every 15 ms (p.21)
STREAM_SLOT_BYTES = 172  # what fits in one 15 ms slot at 115200 baud (p.22)
DEFAULT_BAUD = 115200  # p.4
BAUD_CODES = {300: 0, 600: 1, 1200: 2, 2400: 3, 4800: 4, 9600: 5, 14400: 6, 19200: 7,
              28800: 8, 38400: 9, 57600: 10, 115200: 11}  # fmt: skip  # p.9

MAX_WHEEL_MM_S = 500  # Drive / Drive Direct velocity range (p.13-14)
MAX_RADIUS_MM = 2000  # Drive radius range (p.13)
RADIUS_STRAIGHT = 32767  # also 32768 = 0x8000 (p.13)
RADIUS_SPIN_CCW, RADIUS_SPIN_CW = 1, -1  # p.13

# Robot constants (p.5, p.31).
WHEEL_DIAMETER_MM = 72.0
WHEEL_BASE_MM = 235.0
COUNTS_PER_REV = 508.8
ENCODER_MODULO = 65536  # packets 43/44 are unsigned 16-bit and wrap (p.31)

# Sensor packets: id -> (size in bytes, signed) (OI spec, "Sensor Packets"). 32 and 33 are 1 and 2 bytes of
# "unused" data; peers that guessed otherwise (pycreate2) lose sync on groups containing them.
PACKETS: dict[int, tuple[int, bool]] = {
    7: (1, False), 8: (1, False), 9: (1, False), 10: (1, False), 11: (1, False), 12: (1, False),
    13: (1, False), 14: (1, False), 15: (1, False), 16: (1, False), 17: (1, False), 18: (1, False),
    19: (2, True), 20: (2, True), 21: (1, False), 22: (2, False), 23: (2, True), 24: (1, True),
    25: (2, False), 26: (2, False), 27: (2, False), 28: (2, False), 29: (2, False), 30: (2, False),
    31: (2, False), 32: (1, False), 33: (2, False), 34: (1, False), 35: (1, False), 36: (1, False),
    37: (1, False), 38: (1, False), 39: (2, True), 40: (2, True), 41: (2, True), 42: (2, True),
    43: (2, False), 44: (2, False), 45: (1, False), 46: (2, False), 47: (2, False), 48: (2, False),
    49: (2, False), 50: (2, False), 51: (2, False), 52: (1, False), 53: (1, False), 54: (2, True),
    55: (2, True), 56: (2, True), 57: (2, True), 58: (1, False),
}  # fmt: skip

# What a docking base streams: bumps and drops, cliffs, charging state, voltage, current,
# temperature, charge, capacity, charging sources, OI mode, requested velocities, both
# encoders, light bumper, stasis. 19 ids + 27 data bytes: a 49-byte frame, well inside a slot.
DOCKING_PACKETS: tuple[int, ...] = (
    7, 9, 10, 11, 12, 21, 22, 23, 24, 25, 26, 34, 35, 41, 42, 43, 44, 45, 58,
)  # fmt: skip

BUMP_RIGHT, BUMP_LEFT, DROP_RIGHT, DROP_LEFT = (
    0x01,
    0x02,
    0x04,
    0x08,
)  # packet 7 (OI spec, "Bumps and Wheel Drops")
CLIFF_PACKETS = (9, 10, 11, 12)  # left, front left, front right, right
CLIFF_NAMES = {9: "left", 10: "front left", 11: "front right", 12: "right"}
CHARGING_STATES = {0: "not charging", 1: "reconditioning", 2: "full", 3: "trickle",
                   4: "waiting", 5: "fault"}  # fmt: skip  # packet 21


def _int16(value: int) -> bytes:
    return struct.pack(">h", value)


def _check_ids(ids: Sequence[int]) -> None:
    unknown = [i for i in ids if i not in PACKETS]
    if unknown:
        raise ValueError(f"unknown sensor packet id {unknown[0]}")
    if not 0 < len(ids) < 256:
        raise ValueError("ask for 1..255 packets")


def clamp_speed(mm_s: float) -> int:
    """A wheel or drive velocity in the OI's range, rounded to whole mm/s."""
    return int(max(-MAX_WHEEL_MM_S, min(MAX_WHEEL_MM_S, round(mm_s))))


def drive(velocity_mm_s: float, radius_mm: int) -> bytes:
    """Drive (137): velocity and turn radius; the special radii pass through unclamped (p.13).

    >>> list(drive(-200, 500))
    [137, 255, 56, 1, 244]
    """
    if radius_mm in (RADIUS_STRAIGHT, 32768, -32768):
        radius = -32768  # 0x8000 as a signed int16
    elif radius_mm in (RADIUS_SPIN_CCW, RADIUS_SPIN_CW):
        radius = radius_mm
    else:
        radius = max(-MAX_RADIUS_MM, min(MAX_RADIUS_MM, int(radius_mm)))
    return bytes([DRIVE]) + _int16(clamp_speed(velocity_mm_s)) + _int16(radius)


def drive_direct(right_mm_s: float, left_mm_s: float) -> bytes:
    """Drive Direct (145): the RIGHT wheel's velocity first, then the left's (p.14)."""
    return bytes([DRIVE_DIRECT]) + _int16(clamp_speed(right_mm_s)) + _int16(clamp_speed(left_mm_s))


def stream(ids: Sequence[int]) -> bytes:
    """Stream (148): a frame of these packets every 15 ms from now on (p.21)."""
    _check_ids(ids)
    if frame_length(ids) > STREAM_SLOT_BYTES:
        raise ValueError(f"a frame of {frame_length(ids)} bytes does not fit a 15 ms slot")
    return bytes([STREAM, len(ids), *ids])


def query_list(ids: Sequence[int]) -> bytes:
    """Query List (149): one reply with the packets' data, in the order asked."""
    _check_ids(ids)
    return bytes([QUERY_LIST, len(ids), *ids])


def sensors(packet_id: int) -> bytes:
    """Sensors (142): one packet's data, no header, no checksum."""
    _check_ids([packet_id])
    return bytes([SENSORS, packet_id])


def pause_resume(resume: bool) -> bytes:
    """Pause/Resume Stream (150): 0 pauses, 1 resumes."""
    return bytes([PAUSE_RESUME, 1 if resume else 0])


def data_length(ids: Iterable[int]) -> int:
    """Bytes of data (ids not counted) of these packets, as a Query List reply carries them."""
    return sum(PACKETS[i][0] for i in ids)


def frame_length(ids: Sequence[int]) -> int:
    """Bytes of a whole stream frame of ``ids``: header, N, ids and data, checksum."""
    return 3 + len(ids) + data_length(ids)


def checksum(body: bytes | bytearray) -> int:
    """The byte that makes the sum of the frame, header included, 0 mod 256 (p.22)."""
    return -sum(body) & 0xFF


def _value_format(packet_id: int) -> str:
    size, signed = PACKETS[packet_id]
    return {(1, False): "B", (1, True): "b", (2, False): "H", (2, True): "h"}[(size, signed)]


def encode_values(ids: Sequence[int], values: Mapping[int, int]) -> bytes:
    """The packets' data, concatenated (a Query List reply or the data of Sensors)."""
    fmt = ">" + "".join(_value_format(i) for i in ids)
    return struct.pack(fmt, *(_fit(i, values.get(i, 0)) for i in ids))


def encode_frame(ids: Sequence[int], values: Mapping[int, int]) -> bytes:
    """One stream frame: ``19, N, id1, data1..., id2, data2..., checksum`` (p.22).

    >>> list(encode_frame([29, 13], {29: 537, 13: 0}))
    [19, 5, 29, 2, 25, 13, 0, 163]
    """
    body = bytearray([STREAM_HEADER, frame_length(ids) - 3])
    for i in ids:
        body.append(i)
        body += struct.pack(">" + _value_format(i), _fit(i, values.get(i, 0)))
    body.append(checksum(body))
    return bytes(body)


def _fit(packet_id: int, value: int) -> int:
    """A value wrapped into its packet's range (encoder counts wrap; others are clipped)."""
    size, signed = PACKETS[packet_id]
    span = 1 << (8 * size)
    if packet_id in (43, 44):
        return int(value) % span
    low, high = (-(span >> 1), (span >> 1) - 1) if signed else (0, span - 1)
    return int(max(low, min(high, value)))


def decode_values(ids: Sequence[int], data: bytes) -> dict[int, int]:
    """The values of a Query List reply (the inverse of :func:`encode_values`)."""
    fmt = ">" + "".join(_value_format(i) for i in ids)
    return dict(zip(ids, struct.unpack(fmt, data), strict=True))


class StreamParser:
    """Splits a byte stream into checked frames of one packet list, resynchronising after errors.

    A frame starts with 19 and N (the expected length); it is accepted only when its checksum
    passes and its ids are the ones asked for. After a bad frame the search starts again at the
    byte after that 19, not after the whole bad frame (19 and N may occur inside data), and the
    bad frame is counted in ``corrupt``. Bytes before a header are counted in ``skipped``.
    """

    def __init__(self, ids: Sequence[int]) -> None:
        _check_ids(ids)
        self.ids = tuple(ids)
        self.length = frame_length(ids)
        self._header = bytes([STREAM_HEADER, self.length - 3])
        # Header, N, then (id, value) pairs, then the checksum: unpacked in one call.
        fmt = ">BB" + "".join("B" + _value_format(i) for i in ids) + "B"
        self._struct = struct.Struct(fmt)
        self._buffer = bytearray()
        self.accepted = 0
        self.corrupt = 0
        self.skipped = 0

    def feed(self, data: bytes | bytearray) -> list[dict[int, int]]:
        """Take bytes; return the values of each complete frame that checks, oldest first."""
        buf = self._buffer
        buf += data
        frames: list[dict[int, int]] = []
        pos = 0
        length = self.length
        ids = self.ids
        while True:
            start = buf.find(self._header, pos)
            if start < 0:
                # Keep a trailing 19: it may be the first byte of the next header.
                keep = len(buf) - 1 if buf and buf[-1] == STREAM_HEADER else len(buf)
                self.skipped += keep - pos if keep > pos else 0
                pos = max(pos, keep)
                break
            self.skipped += start - pos
            if start + length > len(buf):
                pos = start
                break
            if sum(buf[start : start + length]) & 0xFF:
                self.corrupt += 1
                pos = start + 1
                continue
            fields = self._struct.unpack_from(buf, start)
            if fields[2:-1:2] != ids:
                self.corrupt += 1
                pos = start + 1
                continue
            frames.append(dict(zip(ids, fields[3:-1:2], strict=True)))
            pos = start + length
        del buf[:pos]
        self.accepted += len(frames)
        return frames


def encoder_delta(now: int, before: int) -> int:
    """Counts travelled between two readings of a wrapping 16-bit counter, in either direction.

    ``((now - before + 32768) mod 65536) - 32768``: right forwards and backwards across the wrap,
    unlike libcreate's rule (its issues #70, #71).
    """
    return ((now - before + 32768) % ENCODER_MODULO) - 32768


@dataclass(frozen=True)
class WheelGeometry:
    """What turns encoder counts into travel: wheel diameter, wheel base, counts per turn."""

    wheel_diameter_mm: float = WHEEL_DIAMETER_MM
    wheel_base_mm: float = WHEEL_BASE_MM
    counts_per_rev: float = COUNTS_PER_REV

    @property
    def m_per_count(self) -> float:
        """Wheel travel per encoder count, metres (0.444565 mm with the spec's constants)."""
        return math.pi * self.wheel_diameter_mm / 1000.0 / self.counts_per_rev

    @property
    def wheel_base_m(self) -> float:
        """Distance between the wheels' contact points, metres."""
        return self.wheel_base_mm / 1000.0


def diff_drive_step(
    x_m: float, y_m: float, heading_rad: float, left_m: float, right_m: float, base_m: float
) -> tuple[float, float, float]:
    """The pose after the wheels travelled ``left_m`` / ``right_m`` (midpoint rule)."""
    ds = (left_m + right_m) / 2.0
    dtheta = (right_m - left_m) / base_m
    mid = heading_rad + dtheta / 2.0
    return x_m + ds * math.cos(mid), y_m + ds * math.sin(mid), heading_rad + dtheta


class EncoderOdometry:
    """Dead reckoning from the two encoder counters (midpoint rule per update).

    ``heading_rad`` is not wrapped, so a move closed on it can turn more than half a turn.
    """

    def __init__(self, geometry: WheelGeometry) -> None:
        self.geometry = geometry
        self.x_m = 0.0
        self.y_m = 0.0
        self.heading_rad = 0.0
        self.left_m = 0.0  # cumulative travel of each wheel since the start
        self.right_m = 0.0
        self._last: tuple[int, int] | None = None

    def update(self, left_counts: int, right_counts: int) -> None:
        """Take a new pair of raw counter readings (packets 43 and 44)."""
        if self._last is None:
            self._last = (left_counts, right_counts)
            return
        dl = encoder_delta(left_counts, self._last[0]) * self.geometry.m_per_count
        dr = encoder_delta(right_counts, self._last[1]) * self.geometry.m_per_count
        self._last = (left_counts, right_counts)
        self.left_m += dl
        self.right_m += dr
        self.x_m, self.y_m, self.heading_rad = diff_drive_step(
            self.x_m, self.y_m, self.heading_rad, dl, dr, self.geometry.wheel_base_m
        )


@dataclass(frozen=True)
class SensorState:
    """The decoded values of one frame of :data:`DOCKING_PACKETS` (missing packets: 0)."""

    bumps_drops: int
    cliffs: tuple[bool, bool, bool, bool]  # left, front left, front right, right
    charging_state: int
    voltage_mv: int
    current_ma: int
    temperature_c: int
    charge_mah: int
    capacity_mah: int
    charging_sources: int
    mode: int
    requested_right_mm_s: int
    requested_left_mm_s: int
    left_counts: int
    right_counts: int
    light_bumper: int
    stasis: int

    @classmethod
    def from_values(cls, v: Mapping[int, int]) -> SensorState:
        """Decode a frame's values (packet id -> raw value)."""
        g = v.get
        return cls(
            bumps_drops=g(7, 0), cliffs=(bool(g(9, 0)), bool(g(10, 0)), bool(g(11, 0)), bool(g(12, 0))),
            charging_state=g(21, 0), voltage_mv=g(22, 0), current_ma=g(23, 0), temperature_c=g(24, 0),
            charge_mah=g(25, 0), capacity_mah=g(26, 0), charging_sources=g(34, 0), mode=g(35, 0),
            requested_right_mm_s=g(41, 0), requested_left_mm_s=g(42, 0), left_counts=g(43, 0),
            right_counts=g(44, 0), light_bumper=g(45, 0), stasis=g(58, 0),
        )  # fmt: skip

    @property
    def bump(self) -> str | None:
        """Which bumper is pressed ('left', 'right', 'both'), or None."""
        bits = self.bumps_drops & (BUMP_LEFT | BUMP_RIGHT)
        return {0: None, BUMP_RIGHT: "right", BUMP_LEFT: "left"}.get(bits, "both")

    @property
    def wheel_drop(self) -> str | None:
        """Which wheel has dropped ('left', 'right', 'both'), or None."""
        bits = self.bumps_drops & (DROP_LEFT | DROP_RIGHT)
        return {0: None, DROP_RIGHT: "right", DROP_LEFT: "left"}.get(bits, "both")

    @property
    def cliff(self) -> str | None:
        """The cliff sensors that see a cliff, comma-separated, or None."""
        names = [CLIFF_NAMES[p] for p, on in zip(CLIFF_PACKETS, self.cliffs, strict=True) if on]
        return ", ".join(names) or None
