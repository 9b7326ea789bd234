"""The GRBL 1.1 protocol core: responses, states, motion timing, realtime commands, alarms."""

from __future__ import annotations

import math

import pytest
from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture

from tropha_cli.protocols.grbl import (
    RX_BUFFER_BYTES,
    float32,
    lround,
    read_float,
    steps_to_position,
    target_steps,
)
from tropha_cli.sim.rig.grbl import BANNER, GrblSettings, GrblSim


def lines(data: bytes) -> list[str]:
    return [line for line in data.decode().split("\r\n") if line]


def idle_sim(**settings: object) -> GrblSim:
    sim = GrblSim(GrblSettings(**settings))  # type: ignore[arg-type]
    sim.feed(b"$X\n")
    return sim


def run_until_idle(
    sim: GrblSim, step_s: float = 0.01, limit_s: float = 60.0
) -> tuple[float, list[str]]:
    out: list[str] = []
    t = 0.0
    while sim.state != "Idle" and t < limit_s:
        out += lines(sim.advance(step_s))
        t += step_s
    return t, out


def test_boot_with_homing_is_alarm_locked() -> None:
    sim = GrblSim(GrblSettings(homing=True))
    out = lines(sim.advance(0))
    assert out == [BANNER, "[MSG:'$H'|'$X' to unlock]"]
    assert lines(sim.feed(b"G0 X-1\n")) == ["error:9"]
    assert lines(sim.feed(b"$X\n")) == ["[MSG:Caution: Unlocked]", "ok"]
    assert sim.state == "Idle"


def test_every_line_gets_one_response_and_empty_lines_ok() -> None:
    sim = idle_sim()
    assert lines(sim.feed(b"G21 G90\n\nG1 X-1\n")) == ["ok", "ok", "error:22"]  # no feed rate yet
    assert lines(sim.feed(b"Q5\n5\nG1 F\nG99\nX-1 X-2\n")) == [
        "error:20",
        "error:1",
        "error:2",
        "error:20",
        "error:25",
    ]


def test_ok_means_planned_and_dwell_ok_means_done() -> None:
    sim = idle_sim()
    assert lines(sim.feed(b"G1 X-10 F600\nG4 P0.001\n")) == ["ok"]  # the dwell waits for the move
    assert sim.state == "Run"
    t, out = run_until_idle(sim, step_s=0.001)
    assert "ok" in out
    assert sim.position == pytest.approx([-10.0, 0.0, 0.0])
    # 10 mm at 10 mm/s with 500 mm/s^2: trapezoid, 0.02 s ramps, total 1.02 s
    assert t == pytest.approx(10 / 10 + 10 / 500, abs=0.005)


def test_triangular_profile_when_too_short_to_cruise() -> None:
    sim = idle_sim(accel_mm_s2=(100.0, 100.0, 100.0))
    sim.feed(b"G0 X-1\n")
    t, _ = run_until_idle(sim, step_s=0.0005)
    assert t == pytest.approx(2 * math.sqrt(1 / 100), abs=0.002)


def test_status_report_fields() -> None:
    sim = idle_sim(status_mask=2, work_offset_mm=(1.0, 2.0, 3.0))  # WPos + Bf
    first = lines(sim.feed(b"?"))[0]
    assert first.startswith(
        "<Idle|WPos:-1.000,-2.000,-3.000|Bf:15,127|FS:0,0|WCO:1.000,2.000,3.000>"
    )
    second = lines(sim.feed(b"?"))[0]
    assert "WCO" not in second and "Ov:100,100,100" in second
    third = lines(sim.feed(b"?"))[0]
    assert "WCO" not in third and "Ov" not in third


def test_feed_hold_decelerates_then_resume_finishes() -> None:
    sim = idle_sim()
    sim.feed(b"G1 X-20 F1200\n")
    sim.advance(0.5)
    sim.feed(b"!")
    assert sim.state == "Hold:1"
    sim.advance(0.2)
    assert sim.state == "Hold:0"
    held = sim.position[0]
    assert held * 400 == pytest.approx(round(held * 400), abs=1e-3)  # a stepper halts on a step
    sim.advance(1.0)
    assert sim.position[0] == held  # stays put while held
    sim.feed(b"~")
    run_until_idle(sim)
    assert sim.position[0] == pytest.approx(-20.0)


def test_reset_in_motion_alarms_after_hold_keeps_position() -> None:
    sim = idle_sim()
    sim.feed(b"G1 X-20 F1200\n")
    sim.advance(0.3)
    out = lines(sim.feed(b"\x18"))
    assert out[:2] == ["ALARM:3", BANNER] and sim.state == "Alarm"
    sim = idle_sim()
    sim.feed(b"G1 X-20 F1200\n")
    sim.advance(0.3)
    sim.feed(b"!")
    sim.advance(0.5)
    out = lines(sim.feed(b"\x18"))
    assert out == [BANNER] and sim.state == "Idle"


def test_reset_during_homing_is_alarm_6() -> None:
    sim = GrblSim(GrblSettings(homing=True))
    sim.advance(0)
    sim.feed(b"$H\n")
    sim.advance(0.1)
    assert lines(sim.feed(b"!")) == [] and sim.state == "Home"  # a feed hold does not stop homing
    assert lines(sim.feed(b"\x18"))[:2] == ["ALARM:6", BANNER] and sim.state == "Alarm"


def test_soft_limit_is_a_critical_alarm_until_reset() -> None:
    sim = idle_sim(max_travel_mm=(50.0, 50.0, 50.0))
    assert lines(sim.feed(b"G0 X-60\n")) == ["ALARM:2", "[MSG:Reset to continue]"]
    assert lines(sim.feed(b"?")) == []  # status is ignored after a critical alarm
    assert lines(sim.feed(b"\x18")) == [BANNER, "[MSG:'$H'|'$X' to unlock]"]
    assert lines(sim.feed(b"G0 X-1\n")) == ["error:9"]


def test_jog_beyond_travel_is_an_error_not_an_alarm() -> None:
    sim = idle_sim(max_travel_mm=(50.0, 50.0, 50.0))
    assert lines(sim.feed(b"$J=X-60 F100\n")) == ["error:15"]
    assert sim.state == "Idle"


def test_rx_buffer_overflow_drops_bytes() -> None:
    sim = idle_sim()
    sim.feed(b"G4 P100\n")  # blocks parsing for 100 s
    sim.feed(b"G0 X-1" + b" " * 200)  # no line end: stays in the RX buffer
    assert len(sim._rx) == RX_BUFFER_BYTES - 1


def test_homing_cycle_and_settings() -> None:
    sim = GrblSim(GrblSettings(homing=True, homing_pulloff_mm=2.0))
    sim.advance(0)
    assert lines(sim.feed(b"$H\n")) == []  # ok only once homed
    assert lines(sim.feed(b"?")) == []  # no status while homing
    _, out = run_until_idle(sim)
    # pulled off by lround(-2 mm x steps/mm): X, Z -800 of 400; Y -17.778 -> -18 of 8.889
    assert out == ["ok"] and sim.position == pytest.approx([-2.0, -18 / 8.889, -2.0], abs=1e-6)
    printout = lines(sim.feed(b"$$\n"))
    assert "$22=1" in printout and "$27=2.000" in printout and printout[-1] == "ok"
    assert ["$100=400.000", "$101=8.889", "$102=400.000"] == [
        line for line in printout if line.startswith("$10") and len(line.split("=")[0]) == 4
    ]
    assert lines(sim.feed(b"$H\n$22=0\n$H\n")) == []  # lines wait while homing
    _, out = run_until_idle(sim)
    out += lines(sim.advance(0.0))
    assert out == ["ok", "ok", "error:5"]


def test_armed_alarm_fires_mid_move() -> None:
    sim = idle_sim()
    sim.feed(b"G1 X-10 F600\n")
    sim.arm_alarm(1)
    _, out = run_until_idle(sim)
    assert "ALARM:1" in out and sim.state == "Alarm"
    assert -10.0 < sim.position[0] < 0.0


def test_check_mode_parses_without_moving_and_resets_on_exit() -> None:
    sim = idle_sim()
    assert lines(sim.feed(b"$C\n")) == ["[MSG:Enabled]", "ok"] and sim.state == "Check"
    assert lines(sim.feed(b"G0 X-10\nG1 X-5\n")) == ["ok", "error:22"]
    sim.advance(1.0)
    assert sim.position == [0.0, 0.0, 0.0]
    assert lines(sim.feed(b"$C\n")) == ["[MSG:Disabled]", "ok", BANNER] and sim.state == "Idle"


def status(sim: GrblSim) -> str:
    return lines(sim.feed(b"?"))[0]


def test_targets_are_planned_to_whole_steps_as_the_firmware_does() -> None:
    sim = idle_sim()  # $101 = 8.889 steps per degree: a direct-drive rotary on Y
    sim.feed(b"G53 G0 Y-85\n")
    run_until_idle(sim)
    # lround(-85 x 8.889) = lround(-755.565) = -756 steps = -85.04893 degrees
    assert sim.position[1] == pytest.approx(-85.04893, abs=1e-5)
    assert status(sim).startswith("<Idle|MPos:0.000,-85.049,0.000|")
    assert lines(sim.feed(b"$101=17.778\n")) == ["ok"]  # Grbl keeps counting steps: -756 of 17.778
    assert status(sim).startswith("<Idle|MPos:0.000,-42.524,0.000|")


def test_half_a_step_rounds_away_from_zero_and_less_than_a_step_does_not_move() -> None:
    sim = idle_sim()
    assert lines(sim.feed(b"$100=2\n")) == ["ok"]  # 2 steps per mm: is step -0.5 exactly
    sim.feed(b"G53 G0 X-0.25\n")
    run_until_idle(sim)
    assert round(-0.5) == 0 and lround(-0.5) == -1  # C's lround, not Python's round
    assert sim.position[0] == -0.5
    assert lines(sim.feed(b"G53 G0 X-0.4\n")) == ["ok"]  # step -0.8 -> -1: where it is already
    assert sim.state == "Idle" and sim.position[0] == -0.5  # an empty block plans nothing
    assert target_steps(-0.0001, 400.0) == 0


def test_numbers_are_read_as_the_firmware_reads_them() -> None:
    """nuts_bolts.c's read_float: the digits as an integer, scaled by 0.01 and 0.1 in single
    precision. -179.154 then lies on the other side of a half step than the correctly rounded
    value: at 8.889 steps per degree Grbl plans step -1592, float() would give -1593."""
    assert read_float("-179.154") != float32(-179.154)
    assert target_steps(read_float("-179.154") or 0.0, 8.889) == -1592
    assert target_steps(float32(-179.154), 8.889) == -1593
    assert [read_float(t) for t in ("12", "+0.5", ".25", "-", "7x")] == [12.0, 0.5, 0.25, None, 7.0]
    assert read_float("123456789") == float32(123456780.0)  # 8 digits kept, the ninth scales
    sim = idle_sim()
    assert lines(sim.feed(b"$101=8.889\n")) == ["ok"]
    sim.feed(b"G53 G0 Y-179.154\n")
    run_until_idle(sim)
    assert sim.position[1] == pytest.approx(steps_to_position(-1592, 8.889), abs=1e-4)
    assert lines(sim.feed(b"G53 G0 Y1.2.3\n")) == ["error:2"]  # still a bad number format


def test_relative_moves_add_up_on_the_parser_position_not_on_the_rounded_steps() -> None:
    sim = idle_sim()
    for _ in range(5):  # -0.05 deg each is 0.44 of a step: alone it would never move
        sim.feed(b"G91 G0 Y-0.05\n")
        run_until_idle(sim)
    # the parser is at -0.25 degrees = step -2.22 -> -2 = -0.225 (gc_state.position is a float)
    assert sim.position[1] == pytest.approx(-2 / 8.889, abs=1e-6)


def test_steps_per_unit_settings_are_checked_like_the_firmware() -> None:
    sim = idle_sim()
    assert lines(sim.feed(b"$101=-1\n")) == ["error:4"]  # negative value
    # 1000 steps/mm at $110 = 3000 mm/min is 50 kHz, above Grbl's 30 kHz step rate
    assert lines(sim.feed(b"$100=1000\n")) == ["error:12"]
    assert lines(sim.feed(b"$100=abc\n")) == ["error:2"]
    assert sim.settings.steps_per_mm == (400.0, 8.889, 400.0)
