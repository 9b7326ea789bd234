"""The charger driver: a python-can bus from the profile, messages from a DBC through cantools.

A listener keeps the latest value of every watched signal with its arrival time (host monotonic
clock: python-can's slcan driver stamps frames with host time anyway, and a monotonic clock is
what staleness needs). ``sample`` waits for N frames that arrived after a given moment.
Silence, staleness and bus errors are :class:`~tropha_cli.errors.ChargerError` naming the message.
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import can

from tropha_cli.errors import ChargerError, DataError, InputError
from tropha_cli.rig.profile import ChargerConfig, SignalRef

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


def load_dbc(path: Path, refs: dict[str, SignalRef]) -> Any:
    """Load a DBC with cantools; check that every named message and signal exists.

    ``refs`` maps a profile field (``charger.current``) to the signal it names.
    """
    import cantools

    path = Path(path)
    if not path.is_file():
        raise InputError(
            f"DBC file {path} not found", hint="check [charger] dbc in the rig profile or --dbc"
        )
    try:
        db = cantools.database.load_file(str(path), database_format="dbc", strict=False)
    except (
        cantools.database.UnsupportedDatabaseFormatError,
        cantools.database.Error,
        UnicodeDecodeError,
    ) as err:
        raise DataError(
            f"DBC file {path} does not parse: {_dbc_problem(str(err), path)}",
            hint="fix that line, or point [charger] dbc at a DBC that cantools can load",
        ) from err
    if not isinstance(db, cantools.database.can.Database):
        raise DataError(f"{path} is not a CAN database", hint="point [charger] dbc at a .dbc file")
    for field_name, ref in refs.items():
        try:
            message = db.get_message_by_name(ref.message)
        except KeyError:
            names = ", ".join(sorted(m.name for m in db.messages)[:12])
            raise DataError(
                f"DBC file {path} has no message {ref.message!r} (profile field {field_name})",
                hint=f"messages in it: {names}",
            ) from None
        if ref.signal not in [s.name for s in message.signals]:
            names = ", ".join(s.name for s in message.signals)
            raise DataError(
                f"DBC file {path}: message {ref.message} has no signal {ref.signal!r} (profile field {field_name})",
                hint=f"signals of {ref.message}: {names}",
            )
    return db


def _dbc_problem(text: str, path: Path) -> str:
    """cantools' complaint, with the line number added where cantools does not give one."""
    text = text.strip()
    if text.startswith('DBC: "') and text.endswith('"'):
        text = text[6:-1]
    if "line " in text:
        return text
    match = re.search(r"^\s*(VAL_ \S+ \S+)", text, re.MULTILINE)
    if match:
        try:
            lines = path.read_text(errors="replace").splitlines()
        except OSError:
            return text
        for number, line in enumerate(lines, start=1):
            if line.strip().startswith(match.group(1)):
                first = text.splitlines()[0]
                return f"line {number}: {first} (first: {match.group(1)})"
    return text.splitlines()[0] if text else "unknown error"


def charger_refs(config: ChargerConfig) -> dict[str, SignalRef]:
    """The profile's signal references by profile field name."""
    refs = {"charger.enable": config.enable, "charger.current": config.current}
    for name in ("voltage", "status", "counter", "current_limit"):
        ref = getattr(config, name)
        if ref is not None:
            refs[f"charger.{name}"] = ref
    return refs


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
    """Keeps the latest decoded values and a short history of the watched messages."""

    def __init__(self, db: Any, config: ChargerConfig) -> None:
        self.config = config
        self.message = db.get_message_by_name(config.current.message)
        self.cond = threading.Condition()
        self.history: deque[ChargerReading] = deque(maxlen=HISTORY_FRAMES)
        self.count = 0
        self.other_frames = 0
        self.decode_errors = 0
        self.lost_frames = 0
        self.error: BaseException | None = None
        self._last_counter: int | None = None
        counter = config.counter
        self._counter_mod = 0
        if counter is not None and counter.message == self.message.name:
            self._counter_mod = 1 << self.message.get_signal_by_name(counter.signal).length

    def on_message_received(self, msg: Any) -> None:
        t_ns = time.monotonic_ns()
        wall_s = time.time()
        if msg.arbitration_id != self.message.frame_id or msg.is_error_frame or msg.is_remote_frame:
            self.other_frames += 1
            return
        try:
            values = self.message.decode(bytes(msg.data), decode_choices=False)
        except Exception:  # a frame that does not fit the DBC: counted, not fatal
            self.decode_errors += 1
            return
        c = self.config
        counter = (
            int(values[c.counter.signal]) if c.counter is not None and self._counter_mod else None
        )
        if counter is not None:
            if self._last_counter is not None:
                self.lost_frames += (counter - self._last_counter - 1) % self._counter_mod
            self._last_counter = counter
        reading = ChargerReading(
            t_ns=t_ns,
            current_a=float(values[c.current.signal]),
            voltage_v=_value(values, c.voltage, self.message.name),
            status=_int_or_none(_value(values, c.status, self.message.name)),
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


def _value(values: dict[str, Any], ref: SignalRef | None, message: str) -> float | None:
    if ref is None or ref.message != message:
        return None
    return float(values[ref.signal])


def _int_or_none(value: float | None) -> int | None:
    return None if value is None else int(value)


class CanCharger:
    """The charger on an open python-can bus."""

    def __init__(self, bus: Any, db: Any, config: ChargerConfig, where: str) -> None:
        self.bus = bus
        self.db = db
        self.config = config
        self.where = where  # "virtual:tropha-sim-1" - for messages
        self.listener = _Listener(db, config)
        self.period_s = self._period_s()
        self._command = db.get_message_by_name(config.enable.message)
        self._notifier = can.Notifier(bus, [self.listener], timeout=0.05)
        self.enabled = False

    def _period_s(self) -> float:
        if self.config.period_ms is not None:
            return self.config.period_ms / 1000.0
        cycle_ms = self.listener.message.cycle_time
        if not cycle_ms:
            raise DataError(
                f"DBC file {self.config.dbc}: message {self.listener.message.name} has no cycle time "
                "(GenMsgCycleTime)",
                hint="set [charger] period_ms in the rig profile",
            )
        return float(cycle_ms) / 1000.0

    @property
    def stale_s(self) -> float:
        """Silence longer than this is an error."""
        return self.config.stale_periods * self.period_s

    def close(self) -> None:
        """Stop the listener thread (the bus is shut down by whoever opened it)."""
        self._notifier.stop(timeout=1.0)

    def enable(self) -> None:
        """Send the enable command (with the current limit, if the profile has one)."""
        self._send_command(True)
        self.enabled = True

    def disable(self) -> None:
        """Send the disable command."""
        self._send_command(False)
        self.enabled = False

    def _send_command(self, on: bool) -> None:
        c = self.config
        values: dict[str, float] = {s.name: 0 for s in self._command.signals}
        values[c.enable.signal] = 1 if on else 0
        if c.current_limit is not None and c.current_limit_a is not None:
            values[c.current_limit.signal] = c.current_limit_a
        data = self._command.encode(values, scaling=True, strict=False)
        msg = can.Message(
            arbitration_id=self._command.frame_id,
            data=data,
            is_extended_id=self._command.is_extended_frame,
        )
        try:
            self.bus.send(msg, timeout=1.0)
        except (can.CanError, OSError) as err:  # pyserial's errors (slcan) are OSErrors
            raise ChargerError(
                f"could not send {self._command.name} to the charger on {self.where}: {err}",
                hint="check the CAN wiring, termination and bit rate ([charger] bitrate)",
            ) from err

    def _check_error(self) -> None:
        if self.listener.error is not None:
            raise ChargerError(
                f"CAN bus {self.where} failed while reading {self.listener.message.name}: {self.listener.error}",
                hint="check the adapter and its cable, then 'tropha rig monitor'",
            ) from self.listener.error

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
    db = load_dbc(config.dbc, charger_refs(config))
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
        charger = CanCharger(bus, db, config, where)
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
