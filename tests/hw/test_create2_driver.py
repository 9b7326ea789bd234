"""The Create 2 driver against the Open Interface simulator on a real pty (and in-process).

Every fault test ends with the wheels stopped and the robot in Passive (checked on the
simulator after the driver's context manager has closed), and with a BaseError that says why.
Reaction times are measured in simulator time, from the first stream frame that carried the
fault to the first Drive Direct 0 0 the simulator heard, on the in-process ``LockstepPort``
(simulated time advances with the driver's reads, so a loaded machine cannot fake a slow
driver); benchmarks/bench_create2.py measures the same over the pty.
"""

from __future__ import annotations

import _thread
import math
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import pytest

from tropha_cli.errors import BaseError, DataError
from tropha_cli.geometry.transforms import wrap_angle
from tropha_cli.hw.create2 import BaseConfig, Create2Base, load_base_config, open_base
from tropha_cli.hw.serial_port import open_serial
from tropha_cli.protocols import create2_oi as oi
from tropha_cli.sim.pty import PtyServer
from tropha_cli.sim.world.create2 import Create2Sim, LockstepPort

ROOT = Path(__file__).resolve().parents[2]
FAST = BaseConfig(
    port="test", speed_mm_s=300, turn_speed_mm_s=300, accel_mm_s2=1500, approach_mm=10
)
STREAM_STOP_S = 0.020  # issue 8, section 7: wheels stopped <= 20 ms after the fault is streamed
DEADMAN_STOP_S = 0.250  # issue 8, section 7


@contextmanager
def robot(
    config: BaseConfig = FAST, **sim_kwargs: object
) -> Iterator[tuple[Create2Base, Create2Sim, PtyServer]]:
    sim = Create2Sim(**sim_kwargs)  # type: ignore[arg-type]
    with PtyServer(sim, name="create2") as server:
        try:
            with (
                open_serial(server.path, config.baud) as port,
                Create2Base(port, config, server.path) as base,
            ):
                yield base, sim, server
        finally:  # what the driver wrote last reaches the simulator before it stops
            heard(lambda: bool(sim.commands) and sim.commands[-1] == bytes([oi.START]))


def heard(done: Callable[[], bool] | None = None, timeout_s: float = 0.5) -> None:
    """Wait until ``done()`` (without one: 30 ms) while the pty thread feeds the simulator."""
    if done is None:
        time.sleep(0.03)
        return
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        time.sleep(0.002)


@contextmanager
def lockstep_robot(
    config: BaseConfig = FAST, time_scale: float = 1.0, **sim_kwargs: object
) -> Iterator[tuple[Create2Base, Create2Sim]]:
    """The driver on the in-process port: simulated time advances with the driver's reads."""
    sim = Create2Sim(**sim_kwargs)  # type: ignore[arg-type]
    with Create2Base(LockstepPort(sim, time_scale=time_scale), config, "lockstep") as base:
        yield base, sim


@contextmanager
def after(seconds: float, action: Callable[[], None]) -> Iterator[None]:
    """Run ``action`` from another thread ``seconds`` from now (a fault during a move)."""
    timer = threading.Timer(seconds, action)
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
        timer.join()


def assert_left_safe(sim: Create2Sim) -> None:
    assert sim.requested == (0, 0), "wheels still commanded"
    assert sim.mode == oi.MODE_PASSIVE, f"mode {sim.mode}, not Passive"


def test_connect_and_close_send_the_expected_commands() -> None:
    with robot(replace(FAST, reset_on_connect=True)) as (base, sim, _):
        assert base.firmware == "r3_robot/tags/release-3.2.6:4975 CLEAN"
        assert base.status().mode == "Safe"
    heard = list(sim.commands)
    assert heard[:6] == [
        oi.pause_resume(False), bytes([oi.RESET]), bytes([oi.START]), oi.sensors(35),
        bytes([oi.SAFE]), oi.stream(oi.DOCKING_PACKETS),
    ]  # fmt: skip
    assert heard[-3:] == [oi.drive_direct(0, 0), oi.pause_resume(False), bytes([oi.START])]
    assert_left_safe(sim)


def test_a_unit_with_only_bootloader_lines_connects() -> None:
    with robot(replace(FAST, reset_on_connect=True), firmware_line=False) as (base, _, _):
        assert base.firmware is None
        assert any(line.startswith("bl-start") for line in base.banner)


def test_a_wifi_unit_reporting_the_mode_one_too_high_is_read_right() -> None:
    with robot(mode_offset=1) as (base, sim, server):
        assert base.mode_offset == 1 and base.status().mode == "Safe"
        base.drive(0.05)  # the raw 3 must not look like a drop, nor the raw 2 like Safe
        with after(0.15, lambda: _locked(server, sim.drop_mode)), pytest.raises(BaseError):
            base.drive(0.3)
    assert_left_safe(sim)


def test_moves_reach_their_targets_on_the_encoders() -> None:
    # Simulated time 4x faster than real: the moves close on encoder counts, not on the clock.
    with lockstep_robot(time_scale=4.0, slip_frac=0.0) as (base, sim):
        base.drive(0.3)
        pose = base.odometry()
        assert pose.x_m == pytest.approx(0.3, abs=0.003) and abs(pose.y_m) < 0.002
        base.turn(math.pi / 2)
        assert math.degrees(base.odometry().theta_rad) == pytest.approx(90, abs=1.0)
        base.turn(-math.pi)  # through more than a half turn is fine too
        assert math.degrees(base.odometry().theta_rad) == pytest.approx(-90, abs=1.5)
        base.drive(-0.1)
        pose = base.odometry()
        assert pose.y_m == pytest.approx(0.1, abs=0.003)
        truth = sim.pose  # no slip: the encoders tell the truth
        assert (truth.x_m, truth.y_m) == pytest.approx((pose.x_m, pose.y_m), abs=0.002)
    assert_left_safe(sim)


def test_moves_ramp_up_within_the_acceleration_limit_and_end_slowly() -> None:
    with robot() as (base, sim, _):
        base.drive(0.25)
        drives = [d for d in sim.drives if d.t_s > 0]
    speeds = [(d.t_s, (d.right_mm_s + d.left_mm_s) / 2) for d in drives]
    for (t0, v0), (t1, v1) in zip(speeds, speeds[1:], strict=False):
        if v1 > v0:
            # One command per 15 ms frame; a frame may be late, and wheel steps are whole mm/s.
            assert v1 - v0 <= FAST.accel_mm_s2 * max(t1 - t0, 0.015) * 1.5 + 30
    assert max(v for _, v in speeds) == pytest.approx(FAST.speed_mm_s, abs=5)
    moving = [v for _, v in speeds if v > 0]
    assert moving[-1] <= FAST.approach_speed_mm_s + 1  # the last part is the slow approach


def _locked(server: PtyServer, action: Callable[[], None]) -> None:
    with server.lock:
        action()


def _reaction_s(sim: Create2Sim) -> float:
    """Simulator time from the first frame that carried the fault to the wheels' stop."""
    assert sim.fault_streamed_s is not None, "the fault never reached the stream"
    stop = sim.first_stop_after(sim.fault_streamed_s)
    assert stop is not None, "the wheels were never stopped"
    return stop - sim.fault_streamed_s


@pytest.mark.parametrize(
    "fault",
    [
        lambda s: s.inject_bump("right"),
        lambda s: s.inject_cliff(9),
        lambda s: s.inject_wheel_drop("left"),
        lambda s: s.drop_mode(),
    ],
    ids=["bump", "cliff", "wheel-drop", "mode-drop"],
)
def test_wheels_stop_within_20_ms_of_simulator_time(fault: Callable[[Create2Sim], None]) -> None:
    with lockstep_robot(replace(FAST, mode="full")) as (base, sim):
        port = base.port
        assert isinstance(port, LockstepPort)

        def inject() -> None:
            with port.lock:  # the simulator is touched between reads only
                fault(sim)

        with after(0.3, inject), pytest.raises(BaseError):
            base.drive(0.5)
        assert _reaction_s(sim) <= STREAM_STOP_S
    assert_left_safe(sim)


@pytest.mark.parametrize("mode", ["safe", "full"])
@pytest.mark.parametrize(
    ("fault", "message"),
    [
        (lambda s: s.inject_bump("left"), "bump \\(left bumper\\)"),
        (lambda s: s.inject_cliff(11), "cliff \\(front right\\)"),
        (lambda s: s.inject_wheel_drop("right"), "wheel drop \\(right\\)"),
    ],
    ids=["bump", "cliff", "wheel-drop"],
)
def test_a_safety_sensor_stops_a_move_within_one_stream_period(
    mode: str, fault: Callable[[Create2Sim], None], message: str
) -> None:
    with robot(replace(FAST, mode=mode)) as (base, sim, server):
        with (
            after(0.3, lambda: _locked(server, lambda: fault(sim))),
            pytest.raises(BaseError, match=message) as err,
        ):
            base.drive(0.5)
        assert err.value.hint
        assert 0.02 < base.odometry().x_m < 0.45  # stopped in the middle, not at the end
    assert_left_safe(sim)


def test_a_mode_drop_to_passive_stops_the_move() -> None:
    with robot() as (base, sim, server):
        with (
            after(0.3, lambda: _locked(server, sim.drop_mode)),
            pytest.raises(BaseError, match="mode dropped to Passive"),
        ):
            base.turn(math.pi)
        base.drive(0.05)  # a new move enters Safe again
        assert base.status().mode == "Safe"
    assert_left_safe(sim)


def test_corrupted_bytes_are_counted_and_the_move_still_completes() -> None:
    with robot(slip_frac=0.0) as (base, sim, server):
        with after(0.2, lambda: _locked(server, lambda: sim.corrupt_next_frames(5))):
            base.drive(0.3)
        assert base.parser.corrupt == 5
        assert base.odometry().x_m == pytest.approx(0.3, abs=0.003)
    assert_left_safe(sim)


def test_a_silent_stream_stops_the_move() -> None:
    with robot() as (base, sim, server):
        started: list[float] = []

        def silence() -> None:
            with server.lock:
                started.append(sim.t_s)
                sim.go_silent(None)

        with after(0.3, silence), pytest.raises(BaseError, match="silent"):
            base.drive(0.5)
        heard(lambda: sim.first_stop_after(started[0]) is not None)
        stop = sim.first_stop_after(started[0])
        # The last frame came up to one period before the silence; then 100 ms without one.
        assert stop is not None and stop - started[0] <= 0.1 + 0.015 + 0.02
        with pytest.raises(BaseError, match="silent"):
            base.drive(0.1)  # refused while silent
        _locked(server, sim.speak)
        time.sleep(0.05)
        base.drive(0.02)  # and fine again once the stream is back
    assert_left_safe(sim)


def test_a_vanished_port_ends_the_move_with_an_error_that_says_so() -> None:
    with robot() as (base, sim, server):
        with after(0.3, server.vanish), pytest.raises(BaseError, match="vanished") as err:
            base.drive(0.5)
        assert "still be driving" in (err.value.hint or "")
        with pytest.raises(BaseError, match="vanished"):
            base.turn(0.5)
    # The OI has no command timeout: the simulated robot, like the real one, drives on.
    assert sim.requested != (0, 0)


def test_the_dead_man_stops_wheels_when_commands_stop() -> None:
    with lockstep_robot() as (base, sim):
        start = sim.t_s
        for _ in range(5):
            base.set_wheels(100, 100)
            time.sleep(0.05)
        time.sleep(0.5)  # the host stops sending
        with base.port.lock:  # type: ignore[attr-defined]
            last = sim.last_motion_command()
            stop = sim.first_stop_after(start)
        assert last is not None and stop is not None
        assert stop > last.t_s  # fed in time, it did not stop early
        assert stop - last.t_s <= DEADMAN_STOP_S
        assert base.deadman_stops == 1
    assert_left_safe(sim)


def test_ctrl_c_during_a_move_stops_the_wheels_and_leaves_passive() -> None:
    with robot() as (base, sim, _):
        with after(0.3, _thread.interrupt_main), pytest.raises(KeyboardInterrupt):
            base.drive(0.5)
        heard(lambda: sim.requested == (0, 0))
        assert sim.requested == (0, 0)
    assert_left_safe(sim)


def test_bumped_robot_may_only_back_off() -> None:
    with robot() as (base, sim, server):
        _locked(server, lambda: sim.inject_bump("both"))
        time.sleep(0.05)
        with pytest.raises(BaseError, match="bump"):
            base.drive(0.1)
        with pytest.raises(BaseError, match="bump"):
            base.turn(0.3)
        base.drive(-0.05)  # backing away from the obstacle is allowed
        assert base.odometry().x_m == pytest.approx(-0.05, abs=0.004)
    assert_left_safe(sim)


def test_no_robot_on_the_port_is_a_clear_error() -> None:
    class Mute:
        """A pty whose far end never answers."""

        def feed(self, data: bytes) -> bytes:
            return b""

        def advance(self, dt_s: float) -> bytes:
            return b""

    with (
        PtyServer(Mute(), name="mute") as server,
        open_serial(server.path, 115200) as port,
        pytest.raises(BaseError, match="no answer from a Create 2") as err,
    ):
        with Create2Base(port, FAST, server.path):
            pass
    assert "baud" in (err.value.hint or "")


def test_open_base_starts_the_simulator_for_sim_url() -> None:
    config = load_base_config(ROOT / "rigs" / "base-sim.toml", ["base.speed_mm_s=250"])
    assert config.speed_mm_s == 250 and config.port == "sim://"
    with open_base(config) as base:
        assert base.name.startswith("sim://") and base.status().mode == "Safe"
        base.turn(0.2)


def test_the_base_table_is_read_strictly(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_text('[base]\nport = "sim://"\nwheel_bas_mm = 230\n', encoding="utf-8")
    with pytest.raises(DataError, match="unknown field 'base.wheel_bas_mm'"):
        load_base_config(path)
    path.write_text('[base]\nport = "sim://"\nmode = "turbo"\n', encoding="utf-8")
    with pytest.raises(DataError, match="'safe' or 'full'"):
        load_base_config(path)
    path.write_text('[base]\nport = "x"\nspeed_mm_s = 900\n', encoding="utf-8")
    with pytest.raises(DataError, match="500 mm/s"):
        load_base_config(path)
    path.write_text(
        '[camera]\nsource = 0\n[base]\nport = "x"\nwheel_base_mm = 230\n', encoding="utf-8"
    )
    assert load_base_config(path).geometry.wheel_base_m == pytest.approx(0.23)


@pytest.mark.slow
def test_soak_many_moves_with_corrupted_frames_keep_odometry_on_the_truth() -> None:
    import random

    rng = random.Random(5)
    with lockstep_robot(time_scale=4.0, slip_frac=0.0) as (base, sim):
        injected = 0
        for _ in range(40):
            with base.port.lock:  # type: ignore[attr-defined]
                count = rng.randrange(0, 3)
                sim.corrupt_next_frames(count)
            injected += count
            if rng.random() < 0.5:
                base.turn(rng.uniform(-math.pi, math.pi))
            else:
                base.drive(rng.uniform(-0.2, 0.2))
        pose, truth = base.odometry(), sim.pose
        assert base.parser.corrupt == injected
    assert math.hypot(pose.x_m - truth.x_m, pose.y_m - truth.y_m) < 0.01
    assert abs(math.degrees(wrap_angle(pose.theta_rad - truth.theta_rad))) < 1.0
    assert_left_safe(sim)
