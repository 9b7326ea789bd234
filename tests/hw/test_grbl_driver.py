"""The GRBL driver: against the simulator over a real pty, and against scripted real exchanges."""

from __future__ import annotations

import csv
import re
import threading
import time
from collections import deque
from dataclasses import replace
from pathlib import Path

import pytest

from tropha_cli.errors import InputError, StageError
from tropha_cli.hw.grbl import GrblStage, classify, move_line, open_stage, parse_status
from tropha_cli.protocols.grbl import (
    ALARM_MEANINGS,
    ERROR_MEANINGS,
    GrblAlarm,
    GrblError,
    format_float,
)
from tropha_cli.rig.profile import load_profile
from tropha_cli.sim.pty import PtyServer
from tropha_cli.sim.rig.grbl import GrblSettings, GrblSim
from tropha_cli.sim.rig.rig import SimulatedRig

PROFILE = load_profile(Path(__file__).resolve().parents[2] / "rigs" / "sim.toml")
STAGE = PROFILE.stage


class ScriptedPort:
    """A serial double that expects exact writes and answers each (pymeasure expected_protocol)."""

    def __init__(self, exchanges: list[tuple[bytes, bytes]]) -> None:
        self.exchanges = deque(exchanges)
        self.buffer = bytearray()
        self.timeout = 0.001

    def write(self, data: bytes) -> int:
        assert self.exchanges, f"unexpected write {data!r}"
        expected, reply = self.exchanges.popleft()
        assert data == expected, f"wrote {data!r}, expected {expected!r}"
        self.buffer += reply
        return len(data)

    @property
    def in_waiting(self) -> int:
        return len(self.buffer)

    def read(self, size: int = 1) -> bytes:
        if not self.buffer:
            time.sleep(0.0005)
            return b""
        out = bytes(self.buffer[:size])
        del self.buffer[:size]
        return out

    def reset_input_buffer(self) -> None:
        self.buffer.clear()

    def assert_done(self) -> None:
        assert not self.exchanges, f"left over: {list(self.exchanges)}"


def crlf(*lines: str) -> bytes:
    return "".join(f"{line}\r\n" for line in lines).encode()


@pytest.fixture
def sim_stage():
    """The simulated stage (booting in Alarm, as with homing switches) and a connected driver."""
    with SimulatedRig(PROFILE, stage=True, charger=False, boot_alarm=True) as sim:
        with open_stage(STAGE, sim.stage_port) as stage:
            yield sim, stage


def test_parse_status_optional_fields() -> None:
    r = parse_status(
        "<Hold:1|WPos:1.000,-2.500,3.000|Bf:15,128|Ln:99|FS:500,8000|Pn:XZ|WCO:0.000,1.551,5.664>"
    )
    assert (r.state, r.substate, r.wpos, r.mpos) == ("Hold", 1, (1.0, -2.5, 3.0), None)
    assert (r.planner_free, r.rx_free, r.line_number, r.feed, r.spindle, r.pins) == (
        15,
        128,
        99,
        500,
        8000,
        "XZ",
    )
    assert r.wco == (0.0, 1.551, 5.664)
    r = parse_status("<Idle|MPos:0.000,0.000,0.000|F:0|Ov:100,100,100|A:SF>")
    assert r.feed == 0 and r.spindle is None and r.overrides == (100, 100, 100)
    assert classify("error:9") == ("error", 9) and classify("ALARM:2") == ("alarm", 2)
    assert classify("Grbl 1.1h ['$' for help]")[0] == "banner"
    assert classify("GrblHAL 1.1f ['$' or '$HELP' for help]")[0] == "banner"
    assert classify("Grbl 3.4 [FluidNC v3.4.2 (wifi) '$' for help]")[0] == "banner"
    assert (
        classify("[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]")[0]
        == "push"
    )
    assert classify(">G54G20:ok") == ("push", ">G54G20:ok")  # startup line: not a stream "ok"


@pytest.mark.realdata
def test_real_status_reports_parse(real_data: Path) -> None:
    text = (real_data / "grbl" / "transcripts_from_issues.txt").read_text()
    reports = re.findall(r"<[A-Z][a-z]+[^<>\s]*>", text)
    reports += ["<" + m for m in re.findall(r"(?<![<\w])(Idle\|MPos:[^>\s]*>)", text)]
    assert len(reports) >= 4
    for line in reports:
        r = parse_status(line)
        assert r.state in ("Idle", "Run", "Hold", "Jog", "Alarm", "Door", "Check", "Home", "Sleep")
        assert r.mpos is not None and len(r.mpos) == 3
    assert any(parse_status(r).feed is None for r in reports)  # the malformed "FS:,0" case


def test_numbers_print_as_grbl_prints_them() -> None:
    # printFloat: scale, add 0.5, truncate; a negative that rounds to zero keeps its sign
    assert [format_float(v, 3) for v in (-85.04893, 8.889, 250.0, -0.0004, 0.0)] == [
        "-85.049", "8.889", "250.000", "-0.000", "0.000",
    ]  # fmt: skip
    assert format_float(1.96850, 4) == "1.9685"  # inches ($13=1)


@pytest.mark.realdata
def test_error_and_alarm_tables_match_grbl_s_own_code_tables(real_data: Path) -> None:
    csv_dir = real_data / "grbl" / "gnea-grbl" / "doc" / "csv"
    for name, table, enum in (
        ("error_codes_en_US.csv", ERROR_MEANINGS, GrblError),
        ("alarm_codes_en_US.csv", ALARM_MEANINGS, GrblAlarm),
    ):
        with open(csv_dir / name, newline="") as handle:
            codes = {int(row[0]) for row in list(csv.reader(handle))[1:] if row}
        assert codes == set(table) == {int(code) for code in enum}, name


@pytest.mark.realdata
def test_connect_against_a_real_transcript(real_data: Path) -> None:
    text = (real_data / "grbl" / "transcripts_from_issues.txt").read_text()
    banner = re.search(r"^Grbl 1\.1f \['\$' for help\]$", text, re.M)
    settings = re.findall(r"^\$\d+=[\d.]+$", text, re.M)
    status = re.search(r"^\[verbose\](<Alarm\|[^\n]*WCO[^\n]*>)$", text, re.M)
    assert banner and settings and status
    port = ScriptedPort([
        (b"\x18", crlf("", banner.group(0))),
        (b"$$\n", crlf(*settings, "ok")),
        (b"?", crlf(status.group(1))),
    ])  # fmt: skip
    stage = GrblStage(port, replace(STAGE, status_poll_hz=1.0), name="COM12")
    stage.connect()
    port.assert_done()
    assert stage.banner == "Grbl 1.1f ['$' for help]" and stage.state == "Alarm"
    assert stage.settings[22] == "1" and stage.settings[130] == "200.000"
    with pytest.raises(StageError, match="Alarm"):
        stage.move_to({"lateral_mm": 1.0})  # refused before anything is written
    port.assert_done()


def test_a_late_second_banner_at_connect_is_survived() -> None:
    banner = "Grbl 1.1h ['$' for help]"
    port = ScriptedPort([
        (b"\x18", crlf("", banner)),
        (b"$$\n", crlf("", banner, "[MSG:'$H'|'$X' to unlock]")),  # our reset acted on late
        (b"$$\n", crlf("$20=0", "$22=1", "ok")),
        (b"?", crlf("<Alarm|MPos:0.000,0.000,0.000|FS:0,0>")),
    ])  # fmt: skip
    stage = GrblStage(port, replace(STAGE, status_poll_hz=1.0), name="/dev/ttyUSB0")
    stage.connect()
    port.assert_done()
    assert stage.state == "Alarm" and stage.settings == {20: "0", 22: "1"}


def test_grblhal_banner_and_a_first_wpos_report_without_wco() -> None:
    port = ScriptedPort([
        (b"\x18", crlf("", "GrblHAL 1.1f ['$' or '$HELP' for help]", "[MSG:'$H'|'$X' to unlock]")),
        (b"$$\n", crlf("$10=0", "ok")),
        (b"?", crlf("<Idle|WPos:-10.000,-50.000,-5.000|FS:0,0>")),  # no WCO in this one
        (b"?", crlf("<Idle|WPos:-10.000,-50.000,-5.000|FS:0,0|Pn:Z>")),
        (b"?", crlf("<Idle|WPos:-10.000,-50.000,-5.000|FS:0,0|WCO:-40.000,-40.000,-30.000>")),
    ])  # fmt: skip
    stage = GrblStage(port, replace(STAGE, status_poll_hz=1.0), name="p")
    assert stage.connect() == "Idle" and stage.banner.startswith("GrblHAL 1.1f")
    assert stage.messages == ["'$H'|'$X' to unlock"]
    # machine = WPos + WCO = (-50, -90, -35): lateral 0, yaw 0, gap 5 + 5 (sim.toml's axes)
    assert stage.pose() == pytest.approx({"lateral_mm": 0.0, "yaw_deg": 0.0, "gap_mm": 10.0})
    port.assert_done()


def test_grbl_0_9_is_refused_by_name() -> None:
    port = ScriptedPort([(b"\x18", crlf("", "Grbl 0.9j ['$' for help]"))])
    stage = GrblStage(port, replace(STAGE, status_poll_hz=1.0), name="/dev/ttyUSB0")
    with pytest.raises(
        StageError, match=r'is "Grbl 0\.9j .*"; tropha speaks the Grbl 1\.1 protocol'
    ):
        stage.connect()


def test_inch_reports_are_converted() -> None:
    port = ScriptedPort([
        (b"\x18", crlf("", "Grbl 1.1h ['$' for help]")),
        (b"$$\n", crlf("$13=1", "ok")),
        (b"?", crlf("<Idle|MPos:-1.9685,-3.5433,-1.5748|FS:0,0>")),  # -50, -90, -40 mm
    ])  # fmt: skip
    stage = GrblStage(port, replace(STAGE, status_poll_hz=1.0), name="p")
    stage.connect()
    assert stage._pose_of(stage.last_status) == pytest.approx(
        {"lateral_mm": 0.0, "yaw_deg": 0.0, "gap_mm": 5.0}, abs=0.002
    )


def test_error_with_grblhal_text_line_names_the_code() -> None:
    target = {"lateral_mm": 2.0}
    line = move_line(STAGE.axes, target)
    port = ScriptedPort([
        (f"{line}\n".encode(), crlf("error:9", "G-code locked out during alarm or jog state.")),
        (b"G4 P0.001\n", crlf("ok")),
    ])  # fmt: skip
    stage = GrblStage(port, replace(STAGE, status_poll_hz=1.0), name="/dev/ttyACM0")
    stage.state = "Idle"
    with pytest.raises(StageError) as err:
        stage.move_to(target)
    assert "error:9 (G-code locked out during alarm or jog)" in err.value.message
    assert "/dev/ttyACM0" in err.value.message and "tropha rig home" in (err.value.hint or "")
    port.assert_done()


# A real Grbl 1.1h's $$ for a rig like rigs/sim.toml: lead screws on X and Z, and a direct-drive
# rotary table on Y (3200 microsteps per turn = 8.889 steps per degree).
ROTARY_SETTINGS = ["$10=1", "$13=0", "$20=0", "$22=1", "$100=400.000", "$101=8.889", "$102=400.000"]


def rotary_stage(
    *move: tuple[bytes, bytes], settings: list[str] = ROTARY_SETTINGS
) -> tuple[GrblStage, ScriptedPort]:
    """A driver connected over a scripted port (parked at yaw 0), then the move's exchanges."""
    port = ScriptedPort([
        (b"\x18", crlf("", "Grbl 1.1h ['$' for help]")),
        (b"$$\n", crlf(*settings, "ok")),
        (b"?", crlf("<Idle|MPos:-50.000,-89.999,-40.000|FS:0,0>")),
        *move,
    ])  # fmt: skip
    stage = GrblStage(port, replace(STAGE, status_poll_hz=1.0), name="/dev/ttyACM0")
    stage.connect()
    return stage, port


def yaw_move(reported_y: str) -> tuple[tuple[bytes, bytes], ...]:
    """A move to yaw 5 (machine Y -85) and the status reports Grbl gives after it (the driver
    reads a position at rest once two reports in a row agree)."""
    line = move_line(STAGE.axes, {"yaw_deg": 5.0})
    report = (b"?", crlf(f"<Idle|MPos:-50.000,{reported_y},-40.000|FS:0,0>"))
    return (
        (f"{line}\n".encode(), crlf("ok")),
        (b"G4 P0.001\n", crlf("ok")),
        report,
        report,
    )


def test_a_rotary_axis_stopping_on_its_nearest_whole_step_has_arrived(
    caplog: pytest.LogCaptureFixture,
) -> None:
    # Grbl plans Y-85 to lround(-85 x 8.889) = lround(-755.565) = -756 steps = -85.0489 degrees
    # and reports "-85.049": yaw 4.951, 0.049 degrees short of 5 (one step is 0.1125 degrees)
    caplog.set_level("DEBUG", logger="tropha_cli.hw.grbl")
    stage, port = rotary_stage(*yaw_move("-85.049"))
    reached = stage.move_to({"yaw_deg": 5.0})
    assert stage.steps_per_unit == {"X": 400.0, "Y": 8.889, "Z": 400.0}
    port.assert_done()
    assert reached == pytest.approx({"lateral_mm": 0.0, "yaw_deg": 4.951, "gap_mm": 5.0}, abs=1e-9)
    assert any(
        "within one step" in r.getMessage() and "4.951" in r.getMessage() for r in caplog.records
    )
    assert any("whole steps of 0.1125 deg ($101=8.889)" in r.getMessage() for r in caplog.records)


def test_an_arrival_more_than_one_step_off_is_refused_naming_the_step() -> None:
    stage, port = rotary_stage(*yaw_move("-85.120"))  # 0.12 degrees short: more than 0.1125
    with pytest.raises(StageError, match=r"stopped at yaw_deg = 4.88, not 5, more than one motor step "
                       r"\(0.1125 deg, \$101=8.889\) away") as err:  # fmt: skip
        stage.move_to({"yaw_deg": 5.0})
    assert "lost steps" in (err.value.hint or "")
    port.assert_done()


def test_without_steps_per_unit_the_arrival_is_checked_to_the_report_resolution() -> None:
    settings = [s for s in ROTARY_SETTINGS if not s.startswith("$101=")]
    stage, _ = rotary_stage(*yaw_move("-85.049"), settings=settings)
    assert "Y" not in stage.steps_per_unit
    with pytest.raises(StageError, match=r"not 5, and the controller did not report \$101"):
        stage.move_to({"yaw_deg": 5.0})


class BufferedPort(ScriptedPort):
    """A controller double that holds streamed lines in a 127-byte RX buffer, one ``ok`` per read."""

    def __init__(self) -> None:
        super().__init__([])
        self.held: deque[bytes] = deque()
        self.peak = 0

    def write(self, data: bytes) -> int:
        if data != b"?":
            self.held.append(data)
            self.peak = max(self.peak, sum(len(line) for line in self.held))
        return len(data)

    def read(self, size: int = 1) -> bytes:
        if self.held and not self.buffer:
            self.held.popleft()
            self.buffer += b"ok\r\n"
        return super().read(size)


def test_streaming_never_overfills_the_127_usable_rx_bytes() -> None:
    port = BufferedPort()
    stage = GrblStage(port, replace(STAGE, status_poll_hz=1.0), name="p")
    lines = ["(" + "x" * 61 + ")"] * 4  # 64 bytes each with the LF: two would make 128
    stage._stream(lines, timeout_s=1.0, what="four lines")
    assert not port.held and port.peak == 64


def test_soft_limits_checked_before_anything_is_sent() -> None:
    port = ScriptedPort([])
    stage = GrblStage(port, STAGE, name="p")
    stage.state = "Idle"
    with pytest.raises(InputError, match="outside the soft limits"):
        stage.move_to({"lateral_mm": 41.0, "yaw_deg": 0.0})
    port.assert_done()


def test_home_then_move_waits_until_idle_at_target(sim_stage) -> None:
    sim, stage = sim_stage
    assert stage.state == "Alarm" and stage.banner == "Grbl 1.1h ['$' for help]"
    with pytest.raises(StageError, match="Alarm"):
        stage.move_to({"lateral_mm": 0.0})
    stage.home()
    reached = stage.move_to({"lateral_mm": 12.5, "yaw_deg": -20.0, "gap_mm": 8.0})
    # Y (yaw) has 8.889 steps/deg: -110 deg is step -977.79, so -978 = -110.0236, printed -110.024
    assert reached == pytest.approx(
        {"lateral_mm": 12.5, "yaw_deg": -20.024, "gap_mm": 8.0}, abs=1e-9
    )
    assert sim.grbl.state == "Idle"  # the driver returned only once motion was over
    assert sim.grbl.position == pytest.approx([-37.5, -978 / 8.889, -37.0], abs=1e-5)


def test_a_move_to_yaw_5_on_the_simulator_stops_on_a_whole_step_and_is_accepted(sim_stage) -> None:
    sim, stage = sim_stage
    stage.unlock()
    reached = stage.move_to({"lateral_mm": 0.0, "yaw_deg": 5.0})
    # the simulator's $101 = 8.889: Y-85 -> lround(-755.565) = -756 steps -> -85.0489 -> "-85.049"
    assert sim.grbl.position[1] == pytest.approx(-756 / 8.889, abs=1e-5)
    assert reached["yaw_deg"] == pytest.approx(4.951, abs=1e-9) and sim.grbl.state == "Idle"
    assert stage.step_size("yaw_deg") == pytest.approx(1 / 8.889)


def test_work_position_reports_with_offset() -> None:
    grbl = GrblSim(GrblSettings(homing=False, status_mask=0, work_offset_mm=(-3.0, 4.0, 1.0)))
    cfg = replace(STAGE, homing=False)
    with PtyServer(grbl, time_scale=50) as server, open_stage(cfg, server.path) as stage:
        assert stage.status().wpos is not None
        reached = stage.move_to({"lateral_mm": 1.0, "yaw_deg": 2.0, "gap_mm": 3.0})
    # yaw 2 is machine Y -88 = step -782.23 -> -782 = -87.974; WPos -91.974 + WCO 4
    assert reached == pytest.approx({"lateral_mm": 1.0, "yaw_deg": 2.026, "gap_mm": 3.0}, abs=1e-9)


def test_error_and_alarm_mid_move(sim_stage) -> None:
    sim, stage = sim_stage
    stage.unlock()
    with sim.grbl_server.lock:
        sim.grbl.inject_error(20)
    with pytest.raises(StageError, match=r"error:20 \(unsupported or invalid G-code\)"):
        stage.move_to({"lateral_mm": 5.0})
    with sim.grbl_server.lock:
        sim.grbl.arm_alarm(1)
    with pytest.raises(StageError, match=r"ALARM:1 \(hard limit") as err:
        stage.move_to({"lateral_mm": -30.0})
    assert "stage state: Alarm" in err.value.message
    assert stage.stop() == "Alarm"  # after a hard limit Grbl stays locked until homed


def test_alarm_while_idle_is_reported_at_the_next_move(sim_stage) -> None:
    sim, stage = sim_stage
    stage.unlock()
    with sim.grbl_server.lock:
        sim.grbl.inject_alarm(1)  # a limit switch bumped between two moves
    time.sleep(0.05)
    with pytest.raises(StageError, match=r"raised ALARM:1 \(hard limit.*stage state: Alarm"):
        stage.move_to({"lateral_mm": 2.0})
    assert stage.state == "Alarm" and sim.grbl.position[0] == pytest.approx(0.0)  # nothing moved


def test_a_feed_hold_from_outside_stops_the_move_at_once(sim_stage) -> None:
    sim, stage = sim_stage
    stage.unlock()
    sim.grbl_server.time_scale = 1.0  # real time: the 90 mm move takes 1.8 s

    def press_hold() -> None:
        with sim.grbl_server.lock:
            sim.grbl.feed(b"!")  # the controller's feed-hold button

    timer = threading.Timer(0.1, press_hold)
    timer.start()
    t0 = time.monotonic()
    with pytest.raises(StageError, match=r"went into Hold:[01] during 'G21 G53 G1 X-90"):
        stage.move_to({"lateral_mm": -40.0})
    timer.join()
    assert time.monotonic() - t0 < 1.0  # not after move_timeout_s
    assert stage.stop() == "Idle" and -90.0 < sim.grbl.position[0] < -0.1


def test_stop_holds_then_resets_without_losing_position(sim_stage) -> None:
    sim, stage = sim_stage
    stage.unlock()
    stage._stream(["G53 G1 X-90 F300"], timeout_s=2.0, what="long move")  # "ok" = planned only
    time.sleep(0.05)
    assert stage.stop() == "Idle"  # feed hold completed before the reset: no ALARM:3
    assert -90.0 < sim.grbl.position[0] < -0.1  # stopped on the way (booted at machine 0)


def test_stop_aborts_a_homing_cycle(sim_stage) -> None:
    sim, stage = sim_stage
    with sim.grbl_server.lock:
        sim.grbl.position[:] = [-90.0, -150.0, -40.0]  # far from the switches: a long cycle
    stage._pending.append("$H\n")
    stage._write(b"$H\n")  # homing ignores '!' and '?' (commands.md): only a reset stops it
    time.sleep(0.1)
    assert sim.grbl.state == "Home"
    assert stage.stop() == "Alarm" and sim.grbl.state == "Alarm"  # ALARM:6, homing reset
    time.sleep(0.2)
    assert sim.grbl.state == "Alarm" and sim.grbl.position != pytest.approx([-1.0, -1.0, -1.0])


def test_ctrl_c_while_homing_stops_the_cycle_on_the_way_out() -> None:
    with SimulatedRig(PROFILE, stage=True, charger=False, boot_alarm=True) as sim:
        with sim.grbl_server.lock:
            sim.grbl.position[:] = [-90.0, -150.0, -40.0]
        with pytest.raises(KeyboardInterrupt), open_stage(STAGE, sim.stage_port) as stage:
            readline = stage._readline

            def ctrl_c_once_homing(timeout_s: float) -> str | None:
                if sim.grbl.state == "Home":
                    stage._readline = readline  # type: ignore[method-assign]
                    raise KeyboardInterrupt
                return readline(timeout_s)

            stage._readline = ctrl_c_once_homing  # type: ignore[method-assign]
            stage.home()
        assert sim.grbl.state == "Alarm"  # reset: ALARM:6, the cycle is over


def test_port_vanishing_is_a_clear_error_with_state_unknown(sim_stage) -> None:
    sim, stage = sim_stage
    stage.unlock()
    sim.grbl_server.vanish()
    with pytest.raises(StageError, match="vanished.*stage state: unknown"):
        stage.move_to({"lateral_mm": 3.0})
    assert stage.state == "unknown" and stage.stop() == "unknown"


# -- a line that drops and repeats bytes (no checksum in Grbl's reports) ------------------------


def test_a_damaged_report_is_skipped_and_asked_again() -> None:
    """The report seen from real Grbl 1.1h mid-move, a comma and digit lost: counted, skipped,
    and the '?' sent again gets the position."""
    good = "<Idle|MPos:-50.000,-89.999,-40.000|FS:0,0>"
    stage, port = rotary_stage()
    port.exchanges.extend([
        (b"?", crlf("<Run|MPos:-2.836,,5.124,0.000|FS:571,0|Pn:PXYZRHS>")),
        (b"?", crlf(good)),
        (b"?", crlf(good)),
    ])  # fmt: skip
    assert stage.pose() == pytest.approx(
        {"lateral_mm": 0.0, "yaw_deg": 0.0, "gap_mm": 5.0}, abs=1e-3
    )
    assert stage.garbled == 1
    port.assert_done()


def test_a_report_with_a_digit_lost_that_still_reads_is_not_believed_alone() -> None:
    """'-89.999' with a 9 lost reads as '-8.999': at rest, a position counts once two reports in a
    row agree."""
    good = crlf("<Idle|MPos:-50.000,-89.999,-40.000|FS:0,0>")
    stage, port = rotary_stage()
    port.exchanges.extend([
        (b"?", crlf("<Idle|MPos:-50.000,-8.999,-40.000|FS:0,0>")), (b"?", good), (b"?", good),
    ])  # fmt: skip
    assert stage.pose()["yaw_deg"] == pytest.approx(0.0, abs=1e-3)
    port.assert_done()


def test_lines_that_never_read_are_a_device_error_naming_the_baud_rate() -> None:
    stage, port = rotary_stage()
    port.exchanges.extend([(b"?", crlf("<Id\x7fe|MPos:0.000"))] * 8)
    with pytest.raises(StageError, match="8 lines in a row that do not read") as err:
        stage.status()
    assert "baud" in (err.value.hint or "")


def test_moves_and_a_sweep_on_a_noisy_line_finish_without_a_traceback(
    tmp_path: Path, capsys
) -> None:
    """A fifth of the reports damaged: 20 moves arrive, and a 100-point sweep measures all."""
    import json

    from cli_runner import run_main

    from tropha_cli.rig.session import open_rig

    profile = load_profile(Path(__file__).resolve().parents[2] / "rigs" / "sim.toml",
                           ["sim.line_noise=0.2"])  # fmt: skip
    with open_rig(profile, charger=False) as rig_:
        for i in range(20):
            target = {"lateral_mm": (i % 5) - 2.0, "yaw_deg": 5.0 * ((i % 3) - 1)}
            reached = rig_.stage.move_to(target)
            assert reached["lateral_mm"] == pytest.approx(target["lateral_mm"], abs=0.003)
            assert reached["yaw_deg"] == pytest.approx(target["yaw_deg"], abs=0.12)  # one step
        assert rig_.sim.grbl.corrupted > 0 and rig_.stage.garbled > 0
    args = ["rig", "sweep", "--rig", "sim", "--set", "sim.line_noise=0.2", "--lateral",
            "-4.5:5:0.5", "--yaw", "-10:10:5", "-o", str(tmp_path / "run"), "--json"]  # fmt: skip
    code, out, err = run_main(args, capsys)
    assert code == 0 and "Traceback" not in err, err
    summary = json.loads(out)
    assert summary["points"] == summary["measured"] == 100
    assert summary["stage_lines_garbled"] > 0
    rows = (tmp_path / "run" / "results.csv").read_text().splitlines()
    assert len([r for r in rows if r and not r.startswith("#")]) == 101  # the header and 100
