"""The Open Interface core: command bytes, frames, the stream parser, encoder odometry.

Checked against the OI spec's own examples (Drive p.13, Stream p.22) and against
figures computed from its constants (0.444565 mm per count, 415 counts for 90 deg, 2249
counts for 1 m).
"""

from __future__ import annotations

import math
import random

import pytest

from tropha_cli.protocols import create2_oi as oi


def test_drive_matches_the_spec_example() -> None:
    assert list(oi.drive(-200, 500)) == [137, 255, 56, 1, 244]  # p.13


def test_drive_keeps_the_special_radii_and_clamps_the_rest() -> None:
    assert oi.drive(100, oi.RADIUS_STRAIGHT)[3:] == b"\x80\x00"  # straight stays straight
    assert oi.drive(100, 32768)[3:] == b"\x80\x00"
    assert oi.drive(100, 1)[3:] == b"\x00\x01"  # spin counter-clockwise, not a 1 mm arc clamp
    assert oi.drive(100, -1)[3:] == b"\xff\xff"
    assert oi.drive(100, 5000)[3:] == (2000).to_bytes(2, "big")
    assert oi.drive(900, 500)[1:3] == (500).to_bytes(2, "big")


def test_drive_direct_sends_the_right_wheel_first() -> None:
    assert list(oi.drive_direct(right_mm_s=100, left_mm_s=-50)) == [145, 0, 100, 255, 206]


def test_stream_frame_matches_the_spec_example() -> None:
    assert list(oi.stream([29, 13])) == [148, 2, 29, 13]
    frame = oi.encode_frame([29, 13], {29: 537, 13: 0})
    assert list(frame) == [19, 5, 29, 2, 25, 13, 0, 163]  # p.22
    assert sum(frame) % 256 == 0
    assert oi.StreamParser([29, 13]).feed(frame) == [{29: 537, 13: 0}]


def test_docking_frame_fits_one_slot() -> None:
    assert oi.frame_length(oi.DOCKING_PACKETS) == 49
    assert oi.frame_length(oi.DOCKING_PACKETS) <= oi.STREAM_SLOT_BYTES
    with pytest.raises(ValueError, match="slot"):
        oi.stream([46, 47, 48, 49, 50, 51] * 10)


def test_query_list_round_trip_with_signed_values() -> None:
    ids = [23, 24, 43, 44]
    values = {23: -1200, 24: -5, 43: 65535, 44: 3}
    assert oi.decode_values(ids, oi.encode_values(ids, values)) == values


def _frames(n: int, seed: int = 1) -> list[tuple[bytes, dict[int, int]]]:
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        values = {i: rng.randrange(0, 1 << (8 * oi.PACKETS[i][0])) for i in oi.DOCKING_PACKETS}
        frame = oi.encode_frame(oi.DOCKING_PACKETS, values)
        out.append((frame, oi.StreamParser(oi.DOCKING_PACKETS).feed(frame)[0]))
    return out


def test_parser_takes_frames_cut_anywhere() -> None:
    frames = _frames(50)
    data = b"".join(f for f, _ in frames)
    parser = oi.StreamParser(oi.DOCKING_PACKETS)
    got: list[dict[int, int]] = []
    rng = random.Random(2)
    pos = 0
    while pos < len(data):
        step = rng.randrange(1, 60)
        got += parser.feed(data[pos : pos + step])
        pos += step
    assert got == [v for _, v in frames]
    assert parser.corrupt == 0


def test_parser_resynchronises_after_a_bad_frame_from_the_byte_after_its_header() -> None:
    ids = [29, 13]
    good = oi.encode_frame(ids, {29: 537, 13: 0})
    # A bad frame whose data hides a complete good frame's start: 19 5 inside it. Dropping the
    # whole bad frame would lose the good one that begins inside it.
    bad = bytes([19, 5, 29]) + good
    parser = oi.StreamParser(ids)
    assert parser.feed(bad) == [{29: 537, 13: 0}]
    assert parser.corrupt == 1


def test_parser_never_accepts_a_corrupted_frame_and_counts_each() -> None:
    frames = _frames(400, seed=3)
    rng = random.Random(4)
    stream = bytearray()
    clean: list[dict[int, int]] = []
    damaged = 0
    for frame, values in frames:
        if rng.random() < 0.3:
            f = bytearray(frame)
            f[rng.randrange(2, len(f))] ^= 1 << rng.randrange(8)  # one flipped bit: never passes
            stream += f
            damaged += 1
        else:
            stream += frame
            clean.append(values)
        if rng.random() < 0.1:
            stream += bytes([19, 46, 7])  # line noise that looks like a header
    parser = oi.StreamParser(oi.DOCKING_PACKETS)
    got = parser.feed(bytes(stream))
    assert got == clean  # every good frame, in order, and nothing else
    assert parser.corrupt >= damaged


@pytest.mark.parametrize(
    ("before", "now", "delta"),
    [
        (100, 150, 50),
        (150, 100, -50),
        (65530, 10, 16),  # forwards across the wrap
        (10, 65530, -16),  # backwards across the wrap: libcreate's rule jumps ~29 m here
        (0, 32767, 32767),
    ],
)
def test_encoder_delta_is_right_in_both_directions(before: int, now: int, delta: int) -> None:
    assert oi.encoder_delta(now, before) == delta


def test_spec_constants_give_the_computed_figures() -> None:
    g = oi.WheelGeometry()
    assert g.m_per_count * 1000 == pytest.approx(0.444565, abs=1e-6)
    assert 1.0 / g.m_per_count == pytest.approx(2249, abs=1)
    quarter_turn_counts = (math.pi / 2) * g.wheel_base_m / 2 / g.m_per_count
    assert quarter_turn_counts == pytest.approx(415, abs=1)


def test_odometry_straight_spin_and_backwards_across_the_wrap() -> None:
    odo = oi.EncoderOdometry(oi.WheelGeometry())
    odo.update(65000, 65000)
    for k in range(1, 23):  # 2249 counts forwards in steps, across the wrap
        c = (65000 + round(2249 * k / 22)) % 65536
        odo.update(c, c)
    assert odo.x_m == pytest.approx(1.0, abs=1e-3) and abs(odo.y_m) < 1e-9
    start = (65000 + 2249) % 65536
    for k in range(1, 23):  # and back again, backwards across the wrap
        c = (start - round(2249 * k / 22)) % 65536
        odo.update(c, c)
    assert odo.x_m == pytest.approx(0.0, abs=1e-3)
    left = right = 65000
    for _ in range(83):  # 415 counts each way: a quarter turn counter-clockwise
        left, right = (left - 5) % 65536, (right + 5) % 65536
        odo.update(left, right)
    assert math.degrees(odo.heading_rad) == pytest.approx(90.0, abs=0.3)
    assert odo.x_m == pytest.approx(0.0, abs=1e-3)


def test_sensor_state_names_what_is_wrong() -> None:
    s = oi.SensorState.from_values({7: oi.BUMP_LEFT | oi.DROP_RIGHT, 10: 1, 12: 1, 35: 2})
    assert (s.bump, s.wheel_drop, s.cliff) == ("left", "right", "front left, right")
    clear = oi.SensorState.from_values({35: 2})
    assert (clear.bump, clear.wheel_drop, clear.cliff) == (None, None, None)
