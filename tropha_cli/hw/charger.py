"""The charger driver: a python-can bus from the profile, messages from a DBC through cantools.

A listener keeps the latest value of every watched signal with its arrival time (host monotonic
clock: python-can's slcan driver stamps frames with host time anyway, and a monotonic clock is
what staleness needs). ``sample`` waits for N frames that arrived after a given moment.
While charging, the command frame is repeated every command period (the heartbeat chargers
want). The profile's values (enable on/off, other command signals, fault values) are resolved
against the DBC once, by ``tropha_cli.protocols.charger_frames.prepare_dbc``, which the
simulated charger node uses too.
Silence, staleness, a status that says fault and bus errors are
:class:`~tropha_cli.errors.ChargerError` naming the message.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol

import can

from tropha_cli.errors import ChargerError, InputError
from tropha_cli.protocols.charger_config import ChargerConfig
from tropha_cli.protocols.charger_frames import ChargerFrames, cycle_s, prepare_dbc

log = logging.getLogger(__name__)

HISTORY_FRAMES = 20000  # frames kept per message for sampling (10 s at 2000 frames/s)
# python-can's slcan driver maps bit rates to Lawicel "Sn" codes; it sends S7 for 750000, and
# Lawicel S7 is 800 kbit/s. So 800k is asked of python-can as 750000, and 750k cannot be had.
SLCAN_BITRATE_ALIASES = {800_000: 750_000}
MAX_CLOCK_SKEW_S = 60.0  # frame stamps further than this from the host clock are not wall-clock


@dataclass(frozen=True)
class ChargerReading:
    """One decoded status frame: receiver current (A), voltage (V), charger state, arrival time."""

    t_ns: int  # host monotonic clock when the listener got it (for staleness)
    current_a: float
    voltage_v: float | None
    status: int | None
    counter: int | None
    bus_time_s: float  # wall-clock time of the frame as the interface stamped it (for freshness)
    battery_share: float | None = None  # the receiver battery's state of charge, 0..1


class Charger(Protocol):
    """A charger that can be switched on and off and whose receiver current can be read."""

    def enable(self) -> None:
        """Start charging."""
        ...

    def disable(self) -> None:
        """Stop charging."""
        ...

    def read(self) -> ChargerReading:
        """The latest fresh reading."""
        ...

    def sample(self, n: int, after_s: float | None = None) -> list[ChargerReading]:
        """``n`` readings of frames stamped after ``after_s`` (wall clock), oldest first."""
        ...


def bus_kwargs(config: ChargerConfig, channel: str | None = None) -> dict[str, Any]:
    """Arguments for ``can.Bus`` from the profile (bit rate quirks of slcan handled)."""
    kwargs: dict[str, Any] = {"interface": config.interface, "channel": channel or config.channel}
    if config.interface == "virtual":
        return kwargs
    bitrate = config.bitrate
    if config.interface == "slcan":
        if bitrate == 750_000:
            raise InputError(
                "an SLCAN adapter cannot run CAN at 750 kbit/s (Lawicel S7 is 800 kbit/s)",
                hint="set [charger] bitrate = 800000 if the bus runs at 800k",
            )
        bitrate = SLCAN_BITRATE_ALIASES.get(bitrate, bitrate)
    kwargs["bitrate"] = bitrate
    return kwargs


class _Listener(can.Listener):
    """Keeps the latest decoded values, a short history of the current message, and the status."""

    def __init__(self, frames: ChargerFrames, config: ChargerConfig) -> None:
        self.config = config
        self.frames = frames
        self.message = frames.current
        self.status_message = frames.status
        self.cond = threading.Condition()
        self.history: deque[ChargerReading] = deque(maxlen=HISTORY_FRAMES)
        self.count = 0
        self.other_frames = 0
        self.decode_errors = 0
        self.lost_frames = 0
        self.error: BaseException | None = None
        self.status: float | None = None  # latest status value ...
        self.status_t_ns: int | None = None  # ... and when it came
        self.status_frames = 0
        self.voltage: float | None = None
        self.battery_share: float | None = None
        self._last_counter: int | None = None
        self._watched = {(self.message.frame_id, self.message.is_extended_frame): self.message}
        if frames.status is not None:
            key = (frames.status.frame_id, frames.status.is_extended_frame)
            self._watched[key] = frames.status
        for ref in (config.voltage, config.battery):
            if ref is not None:
                vm = frames.db.get_message_by_name(ref.message)
                self._watched[(vm.frame_id, vm.is_extended_frame)] = vm
        self._counter_mod = 0
        if config.counter is not None:
            self._counter_mod = 1 << self.message.get_signal_by_name(config.counter.signal).length

    def on_message_received(self, msg: Any) -> None:
        t_ns = time.monotonic_ns()
        wall_s = time.time()
        message = None
        if not (msg.is_error_frame or msg.is_remote_frame):
            message = self._watched.get((msg.arbitration_id, bool(msg.is_extended_id)))
        if message is None:
            self.other_frames += 1
            return
        try:
            values = message.decode(bytes(msg.data), decode_choices=False)
        except Exception:  # a frame that does not fit the DBC: counted, not fatal
            self.decode_errors += 1
            return
        c = self.config
        if c.voltage is not None and c.voltage.message == message.name:
            self.voltage = float(values[c.voltage.signal])
        if c.battery is not None and c.battery.message == message.name:
            self.battery_share = self.frames.battery_share(float(values[c.battery.signal]))
        if c.status is not None and c.status.message == message.name:
            with self.cond:
                self.status = float(values[c.status.signal])
                self.status_t_ns = t_ns
                self.status_frames += 1
        if message is not self.message:
            return
        counter = int(values[c.counter.signal]) if c.counter is not None else None
        if counter is not None:
            if self._last_counter is not None:
                self.lost_frames += (counter - self._last_counter - 1) % self._counter_mod
            self._last_counter = counter
        reading = ChargerReading(
            t_ns=t_ns,
            current_a=float(values[c.current.signal]),
            voltage_v=self.voltage,
            battery_share=self.battery_share,
            status=None if self.status is None else int(self.status),
            counter=counter,
            # Interfaces stamp frames in wall-clock seconds when they receive them, which is
            # earlier than this callback when the listener thread lags; use it if it is sane.
            bus_time_s=float(msg.timestamp)
            if abs(msg.timestamp - wall_s) < MAX_CLOCK_SKEW_S
            else wall_s,
        )
        with self.cond:
            self.history.append(reading)
            self.count += 1
            self.cond.notify_all()

    def on_error(self, exc: Exception) -> None:
        with self.cond:
            self.error = exc
            self.cond.notify_all()

    def stop(self) -> None:
        """Nothing to release."""


class CanCharger:
    """The charger on an open python-can bus.

    While charging is enabled a heartbeat thread sends the command frame every command period:
    real chargers stop, by design, when it stops. A status that says fault, a status message
    that goes silent, or a heartbeat that cannot be sent is a :class:`ChargerError`.
    """

    def __init__(self, bus: Any, frames: ChargerFrames, config: ChargerConfig, where: str) -> None:
        self.bus = bus
        self.frames = frames
        self.db = frames.db
        self.config = config
        self.where = where  # "virtual:tropha-sim-1" - for messages
        self.listener = _Listener(frames, config)
        self.period_s = cycle_s(config.period_ms, frames.current, config.dbc, "period_ms")
        # chargers stop, by design, when their command is not repeated: a period is a must
        self.command_period_s = cycle_s(
            config.command_period_ms, frames.command, config.dbc, "command_period_ms"
        )
        self._command = frames.command
        self._send_lock = threading.Lock()
        self._beat_stop = threading.Event()
        self._beat: threading.Thread | None = None
        self.heartbeat_error: BaseException | None = None
        self.heartbeats = 0  # command frames sent by the heartbeat
        self._notifier = can.Notifier(bus, [self.listener], timeout=0.05)
        self.enabled = False

    @property
    def stale_s(self) -> float:
        """Silence longer than this is an error."""
        return self.config.stale_periods * self.period_s

    def close(self) -> None:
        """Stop the heartbeat and the listener thread (the bus is shut down by whoever opened it)."""
        self._stop_heartbeat()
        self._notifier.stop(timeout=1.0)

    def enable(self) -> None:
        """Send the enable command now, then keep sending it every command period."""
        self._send_command(True)
        self.enabled = True
        self._start_heartbeat()

    def disable(self) -> None:
        """Stop the heartbeat and send the disable command."""
        self._stop_heartbeat()
        self.enabled = False
        self._send_command(False)

    def _start_heartbeat(self) -> None:
        if self._beat is not None and self._beat.is_alive():
            return
        self._beat_stop.clear()
        self.heartbeat_error = None
        self._beat = threading.Thread(target=self._heartbeat, name="charger-heartbeat", daemon=True)
        self._beat.start()

    def _stop_heartbeat(self) -> None:
        self._beat_stop.set()
        if self._beat is not None and self._beat is not threading.current_thread():
            self._beat.join(timeout=2.0)
        self._beat = None

    def _heartbeat(self) -> None:
        due = time.monotonic() + self.command_period_s
        while not self._beat_stop.wait(max(due - time.monotonic(), 0.0)):
            due += self.command_period_s
            try:
                self._send_command(True)
                self.heartbeats += 1
            except ChargerError as err:  # surfaced by read() and sample()
                self.heartbeat_error = err
                with self.listener.cond:
                    self.listener.cond.notify_all()
                return

    def _send_command(self, on: bool) -> None:
        msg = self.frames.command_frame(on)
        try:
            with self._send_lock:
                self.bus.send(msg, timeout=1.0)
        except (can.CanError, OSError) as err:  # pyserial's errors (slcan) are OSErrors
            raise ChargerError(
                f"could not send {self._command.name} to the charger on {self.where}: {err}",
                hint="check the CAN wiring, termination and bit rate ([charger] bitrate)",
            ) from err

    def _check_error(self) -> None:
        lst = self.listener
        if lst.error is not None:
            raise ChargerError(
                f"CAN bus {self.where} failed while reading {lst.message.name}: {lst.error}",
                hint="check the adapter and its cable, then 'tropha rig monitor'",
            ) from lst.error
        if self.heartbeat_error is not None:
            raise ChargerError(
                f"the charging heartbeat stopped: {self.heartbeat_error}",
                hint="check the CAN adapter; the charger stops charging without its command",
            ) from self.heartbeat_error
        if lst.status is not None and self.frames.is_fault(lst.status):
            raise ChargerError(
                f"the charger on {self.where} reports a fault: {self.frames.status_text(lst.status)}",
                hint="see the charger's error signals ('tropha rig monitor'); clear the fault, then retry",
            )
        status = self.frames.status
        if status is not None and status is not lst.message and lst.status_t_ns is not None:
            age_s = (time.monotonic_ns() - lst.status_t_ns) / 1e9
            if age_s > self.stale_s:
                raise ChargerError(
                    f"{status.name} from the charger on {self.where} is stale: last frame "
                    f"{age_s * 1000:.0f} ms ago; expected one every {self.period_s * 1000:g} ms",
                    hint="is the charger still powered and on the bus? Try 'tropha rig monitor'",
                )

    def read(self) -> ChargerReading:
        """The latest reading, waiting up to the staleness time for a first one."""
        deadline_ns = time.monotonic_ns() + int(self.stale_s * 1e9)
        with self.listener.cond:
            while not self.listener.history:
                self._check_error()
                left = (deadline_ns - time.monotonic_ns()) / 1e9
                if left <= 0:
                    raise self._silence(None)
                self.listener.cond.wait(left)
            latest = self.listener.history[-1]
        self._check_error()
        age_s = (time.monotonic_ns() - latest.t_ns) / 1e9
        if age_s > self.stale_s:
            raise self._silence(age_s)
        return latest

    def sample(self, n: int, after_s: float | None = None) -> list[ChargerReading]:
        """``n`` readings of frames stamped after ``after_s`` (wall clock; default now), in order."""
        after_s = time.time() if after_s is None else after_s
        after_ns = time.monotonic_ns() - int((time.time() - after_s) * 1e9)
        lst = self.listener
        deadline_ns = time.monotonic_ns() + int((n * self.period_s + self.stale_s) * 1e9)
        out: list[ChargerReading] = []
        with lst.cond:
            while True:
                self._check_error()
                out = _newest_after(lst.history, after_s)
                if len(out) >= n:
                    return out[:n]
                now = time.monotonic_ns()
                last_ns = lst.history[-1].t_ns if lst.history else None
                if now > deadline_ns or (
                    last_ns is not None and now - max(last_ns, after_ns) > self.stale_s * 1e9
                ):
                    age = None if last_ns is None else (now - last_ns) / 1e9
                    raise self._silence(age, got=len(out), wanted=n)
                lst.cond.wait(min((deadline_ns - now) / 1e9, self.period_s))

    def _silence(self, age_s: float | None, got: int = 0, wanted: int = 1) -> ChargerError:
        name = self.listener.message.name
        period_ms = self.period_s * 1000
        if age_s is None:
            text = f"no {name} frame from the charger on {self.where} within {self.stale_s * 1000:.0f} ms"
        else:
            text = f"{name} from the charger on {self.where} is stale: last frame {age_s * 1000:.0f} ms ago"
        if wanted > 1:
            text += f" (got {got} of {wanted} samples)"
        return ChargerError(
            f"{text}; expected one every {period_ms:g} ms",
            hint="is the charger powered and on this bus at this bit rate? Try 'tropha rig monitor'",
        )

    def stats(self) -> dict[str, int]:
        """Frame counters of the listener."""
        lst = self.listener
        return {
            "frames": lst.count,
            "lost_frames": lst.lost_frames,
            "other_frames": lst.other_frames,
            "decode_errors": lst.decode_errors,
            "status_frames": lst.status_frames,
            "heartbeats": self.heartbeats,
        }


def _newest_after(history: deque[ChargerReading], after_s: float) -> list[ChargerReading]:
    """The readings stamped after ``after_s``, oldest first (scans from the new end)."""
    picked: list[ChargerReading] = []
    for reading in reversed(history):
        if reading.bus_time_s <= after_s:
            break
        picked.append(reading)
    picked.reverse()
    return picked


@contextmanager
def open_charger(
    config: ChargerConfig, channel: str | None = None, options: dict[str, Any] | None = None
) -> Iterator[CanCharger]:
    """Load the DBC, open the bus, listen; on the way out disable charging and shut the bus.

    ``options`` go to ``can.Bus`` after the profile's ``[charger.options]``.
    """
    frames = prepare_dbc(config)
    kwargs = bus_kwargs(config, channel)
    kwargs.update(config.options)
    kwargs.update(options or {})
    where = f"{config.interface}:{kwargs['channel']}"
    try:
        bus = can.Bus(**kwargs)
    except (can.CanError, ValueError, OSError, ImportError) as err:
        raise ChargerError(
            f"cannot open CAN bus {where}: {err}",
            hint="check [charger] interface, channel and bitrate in the rig profile (or --can-interface/--can-channel)",
        ) from err
    charger: CanCharger | None = None
    try:
        charger = CanCharger(bus, frames, config, where)
        yield charger
    finally:
        try:
            if charger is not None:
                try:
                    charger.disable()
                except ChargerError as err:
                    log.warning("could not disable the charger: %s", err)
                charger.close()
        finally:
            _shutdown(bus)


def _shutdown(bus: Any) -> None:
    """Shut the bus down, also when its adapter is gone."""
    try:
        bus.shutdown()
    except (can.CanError, OSError) as err:
        log.warning("CAN bus did not shut down cleanly: %s", err)
        # python-can's slcan driver sends "C" before it closes its serial port, so with the
        # adapter unplugged it raises first and leaves the port open: close it here.
        port = getattr(bus, "serialPortOrig", None)
        if port is not None:
            try:
                port.close()
            except OSError:
                pass
