"""The Create 2 simulator's core, bytes in and out, against the spec's examples and rules."""

from __future__ import annotations

import math
import os

import pytest

from tropha_cli.protocols import create2_oi as oi
from tropha_cli.sim.pty import PtyServer
from tropha_cli.sim.world.create2 import STOP_RAMP_S, Create2Sim, frames_of


def started(mode: int = oi.SAFE, **kwargs: object) -> Create2Sim:
    sim = Create2Sim(**kwargs)  # type: ignore[arg-type]
    sim.feed(bytes([oi.START, mode]))
    return sim


def test_stream_example_of_the_spec() -> None:
    sim = started(signals={29: 537})
    assert sim.feed(bytes([148, 2, 29, 13])) == b""
    assert sim.advance(0.014) == b""
    assert list(sim.advance(0.001)) == [19, 5, 29, 2, 25, 13, 0, 163]  # p.22, 15 ms later


def test_stream_sends_a_frame_every_15_ms_until_paused() -> None:
    sim = started()
    frames = frames_of(sim, oi.DOCKING_PACKETS, 1.5)
    assert len(frames) == 100
    sim.feed(oi.pause_resume(False))
    assert sim.advance(0.5) == b""
    sim.feed(oi.pause_resume(True))
    assert len(oi.StreamParser(oi.DOCKING_PACKETS).feed(sim.advance(0.15))) == 10


def test_sensors_and_query_list_answer_without_header_or_checksum() -> None:
    sim = started(signals={29: 537})
    assert sim.feed(oi.sensors(35)) == bytes([oi.MODE_SAFE])
    assert sim.feed(oi.query_list([29, 13, 35])) == bytes([2, 25, 0, 2])


def test_off_hears_only_start_and_passive_does_not_drive() -> None:
    sim = Create2Sim()
    assert sim.feed(oi.sensors(35)) == b""  # Off: only Start is heard (p.7)
    sim.feed(bytes([oi.START]))
    assert sim.feed(oi.sensors(35)) == bytes([oi.MODE_PASSIVE])
    sim.feed(oi.drive_direct(100, 100))
    sim.advance(0.2)
    assert sim.requested == (0, 0) and sim.pose.x_m == 0.0


def test_drive_example_turns_the_wheels_as_the_radius_says() -> None:
    sim = started()
    sim.feed(oi.drive(-200, 500))  # the spec's example: backwards on a 500 mm radius
    half = oi.WHEEL_BASE_MM / 2
    assert sim.requested == (round(-200 * (500 + half) / 500), round(-200 * (500 - half) / 500))
    sim.feed(oi.drive(100, oi.RADIUS_SPIN_CCW))
    assert sim.requested == (100, -100)


def test_drive_direct_is_right_wheel_first_and_reported_in_41_42() -> None:
    sim = started()
    sim.feed(oi.drive_direct(right_mm_s=120, left_mm_s=-80))
    frame = frames_of(sim, [41, 42], 0.1)[-1]
    assert frame == {41: 120, 42: -80}
    assert sim.heading_rad > 0  # right forwards, left backwards: counter-clockwise


def test_encoders_count_wheel_travel_and_wrap() -> None:
    sim = started(slip_frac=0.0, encoder_start=(65000, 65000))
    sim.feed(oi.drive_direct(200, 200))
    sim.advance(2.0)
    sim.feed(oi.drive_direct(0, 0))
    sim.advance(0.3)
    travelled = sim.pose.x_m
    counts = oi.encoder_delta(sim.encoder("left"), 65000)
    assert sim.encoder("left") < 65000  # wrapped
    assert counts * oi.WheelGeometry().m_per_count == pytest.approx(travelled, abs=1e-3)
    sim.feed(oi.drive_direct(-200, -200))  # and back across the wrap
    sim.advance(2.0)
    sim.feed(oi.drive_direct(0, 0))
    sim.advance(0.3)
    assert sim.encoder("left") > 60000 and sim.pose.x_m == pytest.approx(0.0, abs=2e-3)


def test_slip_is_seeded_and_moves_the_truth_away_from_the_encoders() -> None:
    poses = []
    for seed in (1, 1, 2):
        sim = started(seed=seed, slip_frac=0.05)
        sim.feed(oi.drive_direct(200, 200))
        sim.advance(1.0)
        poses.append(sim.pose)
        wheel_m = oi.encoder_delta(sim.encoder("left"), 0) * sim.geometry.m_per_count
        assert sim.pose.x_m < wheel_m  # the ground moved less than the wheel turned
    assert poses[0] == poses[1] and poses[0] != poses[2]


def test_reset_prints_the_banner_pausing_deaf_while_it_boots_then_off() -> None:
    sim = started()
    text = sim.feed(bytes([oi.RESET])).decode()
    assert text.startswith("bl-start") and "release" not in text
    assert sim.feed(bytes([oi.START])) == b"" and sim.mode == oi.MODE_OFF  # deaf while booting
    rest = sim.advance(0.5).decode()
    assert "r3_robot/tags/release-3.2.6" in rest and rest.rstrip().endswith(
        "battery-current-zero 252"
    )
    assert sim.mode == oi.MODE_OFF and not sim.streaming
    sim.feed(bytes([oi.START]))
    assert sim.mode == oi.MODE_PASSIVE
    short = started(firmware_line=False)
    text = (short.feed(bytes([oi.RESET])) + short.advance(0.5)).decode()
    assert "bl-start" in text and "release" not in text and "battery-current-zero" in text


def test_a_command_cut_short_waits_for_its_bytes() -> None:
    sim = started()
    cmd = oi.drive_direct(100, 100)
    sim.feed(cmd[:3])
    assert sim.requested == (0, 0)
    sim.feed(cmd[3:])
    assert sim.requested == (100, 100)


@pytest.mark.parametrize(
    ("inject", "command", "drops"),
    [
        ("drop", oi.drive_direct(100, 100), True),
        ("cliff", oi.drive_direct(100, 100), True),  # forwards over a cliff
        ("cliff", oi.drive_direct(-100, -100), False),  # reversing straight: not in the list
        ("cliff", oi.drive(-100, 100), True),  # backwards with a tight turn
        ("bump", oi.drive_direct(100, 100), False),  # Safe mode does not stop on bumps
    ],
)
def test_safe_mode_drops_to_passive_where_the_firmware_does(
    inject: str, command: bytes, drops: bool
) -> None:
    sim = started()
    sim.feed(command)
    sim.advance(0.05)
    {"drop": sim.inject_wheel_drop, "cliff": sim.inject_cliff, "bump": sim.inject_bump}[inject]()
    sim.advance(0.05)
    assert (sim.mode == oi.MODE_PASSIVE) == drops
    assert (sim.requested == (0, 0)) == drops


def test_full_mode_has_no_protections() -> None:
    sim = started(oi.FULL)
    sim.feed(oi.drive_direct(100, 100))
    sim.inject_wheel_drop()
    sim.inject_cliff(11)
    sim.advance(0.1)
    assert sim.mode == oi.MODE_FULL and sim.requested == (100, 100)


def test_faults_show_in_the_stream_and_are_time_stamped() -> None:
    sim = started()
    parser = oi.StreamParser(oi.DOCKING_PACKETS)
    sim.feed(oi.stream(oi.DOCKING_PACKETS))
    parser.feed(sim.advance(0.1))
    sim.advance(0.004)
    sim.inject_bump("left")
    frames = parser.feed(sim.advance(0.03))
    assert oi.SensorState.from_values(frames[0]).bump == "left"
    assert sim.fault_streamed_s == pytest.approx(0.105, abs=1e-9)  # the next 15 ms slot


def test_corrupted_silent_and_dropped_streams() -> None:
    sim = started()
    parser = oi.StreamParser(oi.DOCKING_PACKETS)
    sim.feed(oi.stream(oi.DOCKING_PACKETS))
    sim.corrupt_next_frames(3)
    assert len(parser.feed(sim.advance(0.15))) == 7 and parser.corrupt == 3
    sim.go_silent(0.2)
    assert sim.advance(0.19) == b""
    assert len(parser.feed(sim.advance(0.06))) >= 2
    sim.feed(oi.drive_direct(100, 100))
    sim.drop_mode()
    frame = parser.feed(sim.advance(0.02))[-1]
    assert frame[35] == oi.MODE_PASSIVE and sim.requested == (0, 0)


def test_wifi_unit_reports_the_mode_one_too_high() -> None:
    sim = started(mode_offset=1)
    assert sim.feed(oi.sensors(35)) == bytes([oi.MODE_SAFE + 1])


def test_a_quarter_turn_takes_about_415_counts_per_wheel() -> None:
    sim = started(slip_frac=0.0)
    sim.feed(oi.drive_direct(100, -100))
    while sim.heading_rad < math.pi / 2:
        sim.advance(0.001)
    assert oi.encoder_delta(sim.encoder("right"), 0) == pytest.approx(415, abs=3)


def test_closing_the_pty_delivers_what_was_written_and_lets_the_wheels_ramp_down() -> None:
    # The serving thread is never started: only close() can deliver the stop, as on a loaded
    # machine where the harness shuts down right after the driver's last command.
    sim = started()
    sim.feed(oi.drive_direct(300, 300))
    sim.advance(0.5)
    server = PtyServer(sim, name="create2", settle_s=STOP_RAMP_S)
    fd = os.open(server.path, os.O_RDWR | os.O_NOCTTY)
    try:
        os.write(fd, oi.drive_direct(0, 0))
        server.close()
    finally:
        os.close(fd)
    assert sim.requested == (0, 0)
    assert sim.wheels_stopped
