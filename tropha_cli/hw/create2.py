"""The transmitter base: an iRobot Create 2 (Roomba 600) over its Open Interface on a serial port.

Connect (8N1 at the profile's baud), Start, read a banner if one comes, Safe (or Full), then a
stream of the packets a docking base needs, parsed with checksum and resynchronisation in the
driver's own thread. That thread also keeps the safety rules: on a bump, a wheel drop, a cliff,
a mode drop to Passive, 100 ms of silence or a vanished port it stops the wheels at once (within
the stream period that carried the news) and the running move ends in a ``BaseError`` saying
why; and it is the dead-man: wheels commanded to move stop when no command came for 0.2 s
(the OI itself has no command timeout). Moves turn in place or drive straight, closed on
the encoder counts (Drive Direct, right wheel first), with an acceleration limit and a slow
final approach. Leaving the context manager stops the wheels, then puts the robot in Passive,
where it can charge and sleep again.

Page numbers "p.N" refer to the Create 2 Open Interface Specification (2016-08-10).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from tropha_cli.errors import BaseError, DataError, DeviceError
from tropha_cli.geometry.motion import MovePlan
from tropha_cli.geometry.transforms import Pose2D, wrap_angle
from tropha_cli.hw.serial_port import SerialLike, open_serial
from tropha_cli.hw.urls import SIM_URL, served
from tropha_cli.protocols import create2_oi as oi

log = logging.getLogger(__name__)

DEADMAN_S = 0.2  # as the ROS create_robot driver: drive(0, 0) after 0.2 s without a command
SILENCE_S = 0.100  # issue 8: a stream silent this long stops the base
CONNECT_TIMEOUT_S = 1.0  # a frame is due every 15 ms: a second without one means no stream
BANNER_QUIET_S = 0.15  # after Start: the robot has said all it had to say when quiet this long
RESET_QUIET_S = 1.0  # after Reset the robot pauses between the bootloader and firmware lines
BANNER_MAX_S = 8.0  # a Reset banner takes a few seconds on a real robot
BANNER_LAST = b"battery-current-zero"  # the banner's last line on 600-series firmware
STOP_LAG_S = 0.025  # stream age + the firmware's ramp-down: stop this early
SETTLE_FRAMES = 3  # frames with unchanged encoders that mean "stopped"
HEADING_GAIN = 4.0  # (m/s) of wheel-speed difference per m of wheel-travel mismatch
MIN_WHEEL_MM_S = 29  # the wheel controller resolves steps of about 28.5 mm/s (p.13)
_FIRMWARE_MARK = "release-"  # r3_robot/tags/release-3.2.6:4975 CLEAN
_HINT_PROFILE = "see the README, section 'The base (Create 2)', or rigs/base-sim.toml"


@dataclass(frozen=True)
class BaseSimConfig:
    """``[base.sim]``: how the built-in simulator behaves when ``port = "sim://"``."""

    time_scale: float = 1.0
    seed: int = 0
    slip_frac: float = 0.01
    firmware_line: bool = True  # False: a unit that prints only the bootloader lines
    mode_offset: int = 0  # 1: a Wi-Fi unit that reports packet 35 one too high
    # The simulated robot's TRUE wheel geometry, when it differs from what the profile believes
    # (an uncalibrated robot, for 'tropha base calibrate'); None: the profile's.
    wheel_diameter_mm: float | None = None
    wheel_base_mm: float | None = None


@dataclass(frozen=True)
class BaseConfig:
    """The ``[base]`` table of a profile: the port, the robot's constants, speeds and limits."""

    port: str
    baud: int = oi.DEFAULT_BAUD
    mode: str = "safe"  # or "full" (no cliff / wheel-drop protection of the firmware)
    wheel_diameter_mm: float = oi.WHEEL_DIAMETER_MM
    wheel_base_mm: float = oi.WHEEL_BASE_MM
    counts_per_rev: float = oi.COUNTS_PER_REV
    speed_mm_s: float = 150.0  # cruise speed of straight drives
    turn_speed_mm_s: float = 100.0  # wheel speed of turns in place
    accel_mm_s2: float = 300.0
    approach_speed_mm_s: float = 40.0  # the slow final part of every move
    approach_mm: float = 20.0  # wheel travel left when the slow part starts
    deadman_s: float = DEADMAN_S
    silence_ms: float = SILENCE_S * 1000
    reset_on_connect: bool = False  # send Reset (7) and read the banner before Start
    move_timeout_s: float = 30.0
    sim: BaseSimConfig = field(default_factory=BaseSimConfig)

    @property
    def geometry(self) -> oi.WheelGeometry:
        """The wheel constants odometry uses."""
        return oi.WheelGeometry(self.wheel_diameter_mm, self.wheel_base_mm, self.counts_per_rev)

    @property
    def sim_geometry(self) -> oi.WheelGeometry:
        """The wheel constants the simulator moves by: [base.sim]'s true ones, else the profile's."""
        return oi.WheelGeometry(
            self.sim.wheel_diameter_mm or self.wheel_diameter_mm,
            self.sim.wheel_base_mm or self.wheel_base_mm,
            self.counts_per_rev,
        )


def parse_base_table(t: Any) -> BaseConfig:
    """Build a :class:`BaseConfig` from a strict table reader (``tropha_cli.config.Table``)."""
    mode = t.get("mode", str, "safe").lower()
    if mode not in ("safe", "full"):
        raise DataError(f"{t.source}: field 'base.mode' must be 'safe' or 'full', not {mode!r}")
    baud = t.get("baud", int, oi.DEFAULT_BAUD)
    if baud not in oi.BAUD_CODES:
        raise DataError(
            f"{t.source}: field 'base.baud' is {baud}; the OI speaks {sorted(oi.BAUD_CODES)}",
            hint="115200 is the default; 19200 after the BRC pulses or holding Clean (OI spec, Baud)",
        )
    speeds = {k: t.positive(k, getattr(BaseConfig, k)) for k in (
        "speed_mm_s", "turn_speed_mm_s", "approach_speed_mm_s")}  # fmt: skip
    for key, value in speeds.items():
        if value > oi.MAX_WHEEL_MM_S:
            raise DataError(
                f"{t.source}: field 'base.{key}' is {value:g}; the OI drives at most 500 mm/s"
            )
    s = t.table("sim", default={})
    sim = BaseSimConfig(
        time_scale=s.positive("time_scale", 1.0),
        seed=s.get("seed", int, 0),
        slip_frac=s.positive("slip_frac", 0.01, allow_zero=True),
        firmware_line=s.get("firmware_line", bool, True),
        mode_offset=s.get("mode_offset", int, 0),
        wheel_diameter_mm=s.optional_positive("wheel_diameter_mm"),
        wheel_base_mm=s.optional_positive("wheel_base_mm"),
    )
    s.done()
    cfg = BaseConfig(
        port=t.get("port", str),
        baud=baud,
        mode=mode,
        wheel_diameter_mm=t.positive("wheel_diameter_mm", oi.WHEEL_DIAMETER_MM),
        wheel_base_mm=t.positive("wheel_base_mm", oi.WHEEL_BASE_MM),
        counts_per_rev=t.positive("counts_per_rev", oi.COUNTS_PER_REV),
        accel_mm_s2=t.positive("accel_mm_s2", 300.0),
        approach_mm=t.positive("approach_mm", 20.0, allow_zero=True),
        deadman_s=t.positive("deadman_s", DEADMAN_S),
        silence_ms=t.positive("silence_ms", SILENCE_S * 1000),
        reset_on_connect=t.get("reset_on_connect", bool, False),
        move_timeout_s=t.positive("move_timeout_s", 30.0),
        sim=sim,
        **speeds,
    )
    t.done()
    return cfg


def load_base_config(path: Path, settings: Sequence[str] = ()) -> BaseConfig:
    """Read the ``[base]`` table of a profile file (other tables belong to other parts).

    ``settings`` are ``--set base.field=value`` overrides.
    """
    from tropha_cli.config import load_document

    doc = load_document(
        Path(path), "profile", settings, hint=_HINT_PROFILE,
        missing_hint="pass --profile rigs/base-sim.toml",
    )  # fmt: skip
    root = doc.root()
    if "base" not in root:
        raise DataError(f"{path}: missing table [base]", hint=_HINT_PROFILE)
    return parse_base_table(root.table("base"))


@dataclass(frozen=True)
class BaseStatus:
    """What ``tropha base status`` shows: mode, battery, safety sensors, odometry, link health."""

    port: str
    mode: str
    firmware: str | None
    voltage_v: float
    current_a: float
    charge_mah: int
    capacity_mah: int
    charging_state: str
    charging_sources: int
    temperature_c: int
    bump: str | None
    wheel_drop: str | None
    cliff: str | None
    light_bumper: int
    odometry: dict[str, float]
    frames: int
    corrupt_frames: int

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return asdict(self)


class Create2Base:
    """An iRobot Create 2 on an open serial port; implements ``tropha_cli.hw.base.Base``.

    Use as a context manager: entering connects and starts the stream, leaving stops the
    wheels and puts the robot in Passive. ``name`` is the port as the user named it.
    """

    def __init__(self, port: SerialLike, config: BaseConfig, name: str | None = None) -> None:
        self.port = port
        self.config = config
        self.name = name or config.port
        self.firmware: str | None = None
        self.banner: list[str] = []
        self.mode_offset = 0  # 1 on Wi-Fi units that report packet 35 one too high
        self.parser = oi.StreamParser(oi.DOCKING_PACKETS)
        self._odometry = oi.EncoderOdometry(config.geometry)
        self._state: oi.SensorState | None = None
        self._seq = 0  # frames accepted
        self._last_frame_t = 0.0
        self._lock = threading.Lock()  # guards state, odometry and the commanded speeds
        self._cond = threading.Condition(self._lock)
        self._write_lock = threading.Lock()
        self._commanded = (0, 0)  # right, left mm/s, as last sent
        self._last_command_t = 0.0
        self._backing_off = False  # a straight reverse: bumps and cliffs ahead do not stop it
        self._active = False  # a move or a jog wants the wheels to turn
        self._fault: str | None = None
        self._lost: str | None = None  # the port failed; nothing can be sent any more
        self.deadman_stops = 0
        self._stop_thread = threading.Event()
        self._thread: threading.Thread | None = None
        self._connected = False

    # -- context manager -------------------------------------------------------------------------

    def __enter__(self) -> Create2Base:
        try:
            self.connect()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- public ------------------------------------------------------------------------------------

    def connect(self) -> None:
        """Wake the robot (Start, optional Reset + banner), enter Safe / Full, start the stream."""
        self._write(oi.pause_resume(False))  # a stream a killed session left running
        time.sleep(2 * oi.STREAM_PERIOD_S)  # let a frame already on the wire arrive, then drop it
        self._drain_input()
        if self.config.reset_on_connect:
            self._write(bytes([oi.RESET]))
            self._read_banner(RESET_QUIET_S, BANNER_MAX_S)
        self._write(bytes([oi.START]))
        if not self.config.reset_on_connect:
            self._read_banner(BANNER_QUIET_S, BANNER_QUIET_S)  # one just powered on may talk
        reported = self._query_mode()
        if reported not in (oi.MODE_PASSIVE, oi.MODE_PASSIVE + 1):
            raise BaseError(
                f"the Create 2 on {self.name} reports mode {reported} after Start",
                hint="check that this port is a Create 2 and that 8N1 at the right baud is set",
            )
        self.mode_offset = reported - oi.MODE_PASSIVE
        if self.mode_offset:
            log.warning("the Create 2 on %s reports packet 35 one too high; corrected", self.name)
        self._write(bytes([oi.SAFE if self.config.mode == "safe" else oi.FULL]))
        self._write(oi.stream(oi.DOCKING_PACKETS))
        self._last_frame_t = time.monotonic()
        self._last_command_t = self._last_frame_t
        self._thread = threading.Thread(target=self._run, name=f"create2-{self.name}", daemon=True)
        self._thread.start()
        state = self._wait_frame(CONNECT_TIMEOUT_S)
        if state is None:
            raise BaseError(
                f"no sensor stream from the Create 2 on {self.name}",
                hint="check the cable, the baud rate ([base] baud) and that the robot is on",
            )
        self._connected = True
        if state.mode - self.mode_offset < self._wanted_mode:
            log.warning(
                "the Create 2 on %s stays in %s: on its charger, lifted, or over a cliff?",
                self.name, oi.MODE_NAMES.get(state.mode - self.mode_offset, "?"),
            )  # fmt: skip

    def close(self) -> None:
        """Stop the wheels, stop the stream, then Passive (Start): the robot may charge again."""
        try:
            self.stop()
        finally:
            self._stop_thread.set()
            if self._thread is not None and self._thread is not threading.current_thread():
                self._thread.join(timeout=1.0)
            if self._lost is None:
                try:
                    self._write(oi.pause_resume(False))
                    self._write(bytes([oi.START]))  # Passive (p.7)
                except BaseError as err:
                    log.warning("could not put the Create 2 on %s in Passive: %s", self.name, err)

    def stop(self) -> None:
        """Stop the wheels now (safe to call at any time, also after an error)."""
        with self._lock:
            self._active = False
            self._fault = None  # acknowledged: the next motion is a new intent
        if self._lost is None:
            try:
                self._command(0, 0)
            except BaseError as err:
                log.warning("could not stop the Create 2 on %s: %s", self.name, err)

    def odometry(self) -> Pose2D:
        """The pose from the encoders since connecting (``odom`` frame)."""
        with self._lock:
            o = self._odometry
            return Pose2D(o.x_m, o.y_m, wrap_angle(o.heading_rad))

    def sensors(self) -> oi.SensorState:
        """The latest checked frame's values."""
        with self._lock:
            if self._state is None:
                raise BaseError(f"no sensor frame from the Create 2 on {self.name} yet")
            return self._state

    def status(self) -> BaseStatus:
        """Mode, battery, safety sensors, odometry and link counters, from the latest frame."""
        s = self.sensors()
        pose = self.odometry()
        return BaseStatus(
            port=self.name,
            mode=oi.MODE_NAMES.get(s.mode - self.mode_offset, f"unknown ({s.mode})"),
            firmware=self.firmware,
            voltage_v=s.voltage_mv / 1000, current_a=s.current_ma / 1000,
            charge_mah=s.charge_mah, capacity_mah=s.capacity_mah,
            charging_state=oi.CHARGING_STATES.get(s.charging_state, str(s.charging_state)),
            charging_sources=s.charging_sources, temperature_c=s.temperature_c,
            bump=s.bump, wheel_drop=s.wheel_drop, cliff=s.cliff, light_bumper=s.light_bumper,
            odometry={"x_mm": pose.x_m * 1000, "y_mm": pose.y_m * 1000,
                      "theta_deg": math.degrees(pose.theta_rad)},
            frames=self.parser.accepted, corrupt_frames=self.parser.corrupt,
        )  # fmt: skip

    def set_wheels(self, right_mm_s: float, left_mm_s: float) -> None:
        """Jog: drive the wheels at these speeds until the next call; repeat within 0.2 s.

        The dead-man stops the wheels when no call came for ``deadman_s``.
        """
        self._raise_fault()  # a jog the safety thread stopped stays stopped until stop()
        backwards = right_mm_s < 0 and right_mm_s == left_mm_s
        self._check_ready(backwards)
        with self._lock:
            self._active = bool(right_mm_s or left_mm_s)
            self._backing_off = backwards
        self._command(right_mm_s, left_mm_s)

    def turn(self, angle_rad: float) -> None:
        """Turn in place by ``angle_rad`` (counter-clockwise positive), closed on the encoders."""
        if angle_rad == 0.0:
            return
        sign = 1.0 if angle_rad > 0 else -1.0
        travel = abs(angle_rad) * self.config.wheel_base_mm / 2000.0
        self._move("turn", sign, travel, self.config.turn_speed_mm_s / 1000.0)

    def drive(self, distance_m: float) -> None:
        """Drive ``distance_m`` straight (negative = backwards), closed on the encoders."""
        if distance_m == 0.0:
            return
        sign = 1.0 if distance_m > 0 else -1.0
        self._move("drive", sign, abs(distance_m), self.config.speed_mm_s / 1000.0)

    def execute(self, plan: MovePlan) -> Pose2D:
        """Run a rotate / go-straight / rotate plan; return the pose the odometry believes in."""
        self.turn(plan.rotate1_rad)
        self.drive(plan.straight_m)
        self.turn(plan.rotate2_rad)
        return self.odometry()

    # -- moves -------------------------------------------------------------------------------------

    def _move(self, kind: str, sign: float, target_m: float, cruise: float) -> None:
        """Run one move; wheel travel ``target_m`` (per wheel, for turns) at up to ``cruise`` m/s."""
        backwards = kind == "drive" and sign < 0
        self._check_ready(backwards)
        cfg = self.config
        accel = cfg.accel_mm_s2 / 1000.0
        v_app = min(cfg.approach_speed_mm_s / 1000.0, cruise)
        approach = cfg.approach_mm / 1000.0
        with self._lock:
            start_r, start_l = self._odometry.right_m, self._odometry.left_m
            seq = self._seq
            self._active = True
            self._backing_off = backwards
            self._fault = None
        timeout = cfg.move_timeout_s + 2 * target_m / cruise  # a stall, not a long move
        deadline = time.monotonic() + timeout
        v = 0.0
        last_t = time.monotonic()
        try:
            while True:
                with self._cond:
                    seq = self._newer_frame(seq, 0.05)
                    dr = self._odometry.right_m - start_r
                    dl = self._odometry.left_m - start_l
                self._raise_fault()
                now = time.monotonic()
                if now > deadline:
                    raise BaseError(
                        f"the Create 2 on {self.name} did not finish a {kind} in {timeout:.0f} s",
                        hint="check that the wheels turn freely (a stall, a carpet edge?)",
                    )
                if kind == "drive":
                    done, mismatch = sign * (dr + dl) / 2, dr - dl
                else:
                    done, mismatch = sign * (dr - dl) / 2, dr + dl
                remaining = target_m - done
                if remaining <= max(v, v_app) * STOP_LAG_S:
                    break
                dt = min(now - last_t, 0.1)
                last_t = now
                if remaining <= approach:
                    want = v_app
                else:
                    want = min(cruise, math.sqrt(v_app**2 + 2 * accel * (remaining - approach)))
                v = min(want, v + accel * dt) if want > v else want
                v = max(v, MIN_WHEEL_MM_S / 1000.0)
                fix = HEADING_GAIN * mismatch
                if kind == "drive":
                    right, left = sign * v - fix, sign * v + fix
                else:
                    right, left = sign * v - fix / 2, -sign * v - fix / 2
                self._command(right * 1000, left * 1000)
            self._command(0, 0)
            self._settle(seq)
        finally:
            self.stop()

    def _settle(self, seq: int) -> None:
        """Wait until the encoders stand still (a few frames unchanged) after a stop."""
        still, last = 0, None
        deadline = time.monotonic() + 1.0
        while still < SETTLE_FRAMES and time.monotonic() < deadline:
            with self._cond:
                seq = self._newer_frame(seq, 0.05)
                counts = (self._odometry.left_m, self._odometry.right_m)
            self._raise_fault()
            still = still + 1 if counts == last else 0
            last = counts

    def _newer_frame(self, seq: int, timeout_s: float) -> int:
        """Wait (holding ``_cond``) for a frame after number ``seq`` or a fault; the newest number."""
        self._cond.wait_for(lambda: self._seq != seq or self._fault is not None, timeout_s)
        return self._seq

    @property
    def _wanted_mode(self) -> int:
        return oi.MODE_SAFE if self.config.mode == "safe" else oi.MODE_FULL

    def _check_ready(self, backwards: bool) -> None:
        """Refuse to start a motion the safety rules would stop at once; re-enter Safe / Full."""
        if self._lost is not None:
            raise self._error(self._lost)
        age = time.monotonic() - self._last_frame_t
        if age > self.config.silence_ms / 1000:
            raise self._error(f"its sensor stream is silent ({age * 1000:.0f} ms)")
        s = self.sensors()
        reason = self._unsafe(s, backwards, check_mode=False)
        if reason is not None:
            raise self._error(reason)
        if s.mode - self.mode_offset < self._wanted_mode:
            # A safety drop earlier; the user asks for a new motion: enter the mode again.
            self._write(bytes([oi.SAFE if self.config.mode == "safe" else oi.FULL]))
            deadline = time.monotonic() + 0.2
            while time.monotonic() < deadline:
                state = self._wait_frame(0.05)
                if state is not None and state.mode - self.mode_offset >= self._wanted_mode:
                    return
            raise self._error(
                f"it stays in {oi.MODE_NAMES.get(s.mode - self.mode_offset, '?')} and will not drive"
            )

    def _unsafe(self, s: oi.SensorState, backwards: bool, check_mode: bool = True) -> str | None:
        """Why the wheels must stop now, or None."""
        if s.wheel_drop:
            return f"wheel drop ({s.wheel_drop})"
        if s.bump and not backwards:
            return f"bump ({s.bump} bumper)"
        if s.cliff and not backwards:
            return f"cliff ({s.cliff})"
        if check_mode and s.mode - self.mode_offset < self._wanted_mode:
            name = oi.MODE_NAMES.get(s.mode - self.mode_offset, str(s.mode))
            return f"its mode dropped to {name}"
        return None

    def _error(self, reason: str) -> BaseError:
        hints = {
            "bump": "clear the obstacle, or back off: 'tropha base drive --profile P -- -50'",
            "cliff": "move the robot away from the edge by hand (or back off straight)",
            "wheel": "put the robot down on the floor",
            "its mode": "a cliff, wheel drop or charger made the robot leave Safe; check it, then retry",
            "its sensor": "check the cable; the robot may be off or asleep (press Clean to wake it)",
            "the port": "check the cable and the port; the base may still be driving: stop it by hand",
        }
        hint = next((h for k, h in hints.items() if reason.startswith(k)), None)
        return BaseError(f"the Create 2 on {self.name} stopped: {reason}", hint=hint)

    def _raise_fault(self) -> None:
        with self._lock:
            fault = self._fault
        if fault is not None:
            raise self._error(fault)

    # -- the driver's thread -------------------------------------------------------------------

    def _run(self) -> None:
        """Read and parse the stream, keep the safety rules and the dead-man."""
        silence = self.config.silence_ms / 1000
        while not self._stop_thread.is_set():
            try:
                data = self.port.read(max(1, self.port.in_waiting))
            except (OSError, ValueError) as err:  # SerialException is an OSError
                self._port_lost(err)
                return
            now = time.monotonic()
            frames = self.parser.feed(data) if data else []
            halt: str | None = None
            with self._cond:
                for values in frames:
                    state = oi.SensorState.from_values(values)
                    self._state = state
                    self._odometry.update(state.left_counts, state.right_counts)
                    self._seq += 1
                    self._last_frame_t = now
                    if self._active and halt is None:
                        halt = self._unsafe(state, self._backing_off)
                if halt is None and self._connected and now - self._last_frame_t > silence:
                    if self._active or self._commanded != (0, 0):
                        halt = f"its sensor stream is silent ({(now - self._last_frame_t) * 1000:.0f} ms)"
                deadman = (
                    halt is None
                    and self._commanded != (0, 0)
                    and now - self._last_command_t > self.config.deadman_s
                )
                if frames:
                    self._cond.notify_all()
            if halt is not None:
                self._halt(halt)
            elif deadman:
                self.deadman_stops += 1
                log.warning("no command for %.2f s: stopping the Create 2 on %s",
                            self.config.deadman_s, self.name)  # fmt: skip
                self._safe_command(0, 0)

    def _halt(self, reason: str) -> None:
        """Stop the wheels first, then tell the move why (so its error follows the stop)."""
        log.warning("stopping the Create 2 on %s: %s", self.name, reason)
        with self._write_lock:  # no motion command can slip in between fault and stop
            with self._lock:
                self._fault = reason
                self._active = False
                self._commanded = (0, 0)
                self._last_command_t = time.monotonic()
            try:
                self._send(oi.drive_direct(0, 0))
            except BaseError as err:
                log.error("could not stop the Create 2 on %s: %s", self.name, err)
        with self._cond:
            self._cond.notify_all()

    def _port_lost(self, err: BaseException) -> None:
        with self._cond:
            self._lost = f"the port vanished ({err})"
            self._fault = self._lost
            self._active = False
            self._cond.notify_all()
        log.error("the Create 2 on %s is gone: %s; it may still be driving", self.name, err)

    def _safe_command(self, right: float, left: float) -> None:
        try:
            self._command(right, left)
        except BaseError as err:
            log.error("could not stop the Create 2 on %s: %s", self.name, err)

    # -- bytes ---------------------------------------------------------------------------------

    def _command(self, right_mm_s: float, left_mm_s: float) -> None:
        """Drive Direct, right wheel first (p.14); feeds the dead-man.

        A motion command is refused once the safety thread has stopped the wheels (checked
        under the write lock, so a stop can never be overtaken by a late motion command).
        """
        wheels = (oi.clamp_speed(right_mm_s), oi.clamp_speed(left_mm_s))
        with self._write_lock:
            with self._lock:
                if wheels != (0, 0) and (self._fault is not None or not self._active):
                    fault = self._fault
                    wheels = (0, 0)
                else:
                    fault = None
                self._commanded = wheels
                self._last_command_t = time.monotonic()
            if fault is not None:
                raise self._error(fault)
            self._send(oi.drive_direct(*wheels))

    def _write(self, data: bytes) -> None:
        """Write one command in one piece: a cut-short command swallows the next one (p.8)."""
        with self._write_lock:
            self._send(data)

    def _send(self, data: bytes) -> None:
        if self._lost is not None:
            raise self._error(self._lost)
        try:
            written = self.port.write(data)
        except (OSError, ValueError) as err:
            self._port_lost(err)
            raise self._error(self._lost or "the port vanished") from err
        if written is not None and written != len(data):
            raise BaseError(
                f"only {written} of {len(data)} bytes reached the Create 2 on {self.name}",
                hint="check the cable; power-cycle the robot if it stops answering",
            )

    def _drain_input(self) -> None:
        try:
            self.port.reset_input_buffer()
        except (OSError, ValueError) as err:
            self._port_lost(err)
            raise self._error(self._lost or "the port vanished") from err

    def _read_raw(
        self, quiet_s: float, limit_s: float, want: int | None = None, last_line: bytes = b""
    ) -> bytes:
        """Bytes until ``want`` arrived, a whole line starting ``last_line`` came, nothing came
        for ``quiet_s``, or ``limit_s`` passed."""
        out = bytearray()
        start = last = time.monotonic()
        while True:
            try:
                chunk = self.port.read(max(1, self.port.in_waiting))
            except (OSError, ValueError) as err:
                self._port_lost(err)
                raise self._error(self._lost or "the port vanished") from err
            now = time.monotonic()
            if chunk:
                out += chunk
                last = now
            if want is not None and len(out) >= want:
                return bytes(out)
            if last_line and last_line in out and out.endswith(b"\n"):
                return bytes(out)
            if now - last > quiet_s or now - start > limit_s:
                return bytes(out)

    def _read_banner(self, quiet_s: float, limit_s: float) -> None:
        """Keep the text lines a Reset or power-on prints; the firmware line is optional."""
        raw = self._read_raw(quiet_s, limit_s, last_line=BANNER_LAST)
        lines = [ln.strip() for ln in raw.decode("ascii", "replace").splitlines() if ln.strip()]
        self.banner += lines
        for line in lines:
            if _FIRMWARE_MARK in line:
                self.firmware = line
        if lines and self.firmware is None:
            log.info("the Create 2 on %s printed no firmware line (bootloader only)", self.name)

    def _query_mode(self) -> int:
        self._write(oi.sensors(35))
        raw = self._read_raw(0.5, 0.5, want=1)
        if not raw:
            raise BaseError(
                f"no answer from a Create 2 on {self.name}",
                hint="check the cable and that the robot is on (press Clean); [base] baud is "
                f"{self.config.baud}: 19200 after the BRC pulses or holding Clean (OI spec, Baud)",
            )
        return raw[-1]

    def _wait_frame(self, timeout_s: float) -> oi.SensorState | None:
        with self._cond:
            seq = self._seq
            self._cond.wait_for(lambda: self._seq != seq or self._lost is not None, timeout_s)
            return self._state if self._seq != seq else None


@contextmanager
def open_base(config: BaseConfig, port: str | None = None) -> Iterator[Create2Base]:
    """Open the base of ``config`` (``sim://``: start the simulator on a pty) and connect.

    ``port`` overrides ``config.port``. On the way out: wheels stopped, Passive, port closed,
    simulator stopped, in that order.
    """
    url = port or config.port
    with ExitStack() as stack:
        name = url
        endpoint = stack.enter_context(served("create2", url, config))
        if endpoint != url:
            name, url = f"{SIM_URL} ({endpoint})", endpoint
        try:
            serial_port = stack.enter_context(open_serial(url, config.baud, what="Create 2 port"))
        except DeviceError as err:
            raise BaseError(
                err.message,  # "cannot open Create 2 port URL: why", said once
                hint="check [base] port in the profile (list ports with "
                "'python -m serial.tools.list_ports'); the robot's cable shows up as a USB serial port",
            ) from err
        for attr, value in (("bytesize", 8), ("parity", "N"), ("stopbits", 1)):
            # 8N1 explicitly: with 7 data bits Clean (0x87) arrives as Reset (0x07).
            if hasattr(serial_port, attr):
                setattr(serial_port, attr, value)
        yield stack.enter_context(Create2Base(serial_port, config, name))
