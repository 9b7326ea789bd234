"""A charger profile resolved against its DBC: the frames both the driver and the simulated node
speak.

The profile's values (enable on/off, other command signals, limits, fault values) are resolved
against the DBC once, by :func:`prepare_dbc`. The charger driver (``tropha_cli.hw.charger``)
sends and decodes these frames; the simulated charger node (``tropha_cli.sim.rig.charger_node``)
answers them. Neither imports the other.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from tropha_cli.errors import DataError
from tropha_cli.protocols.charger_config import ChargerConfig, SignalLayout, SignalRef


def load_dbc(path: Path, refs: dict[str, SignalRef]) -> Any:
    """Load a DBC with cantools; check that every named message and signal exists.

    ``refs`` maps a profile field (``charger.current``) to the signal it names.
    """
    import cantools

    path = Path(path)
    if not path.is_file():
        raise DataError(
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
        message = _message(db, ref, field_name, path)
        if ref.signal not in [s.name for s in message.signals]:
            names = ", ".join(s.name for s in message.signals)
            raise DataError(
                f"DBC file {path}: message {ref.message} has no signal {ref.signal!r} (profile field {field_name})",
                hint=f"signals of {ref.message}: {names}",
            )
    return db


def _message(db: Any, ref: SignalRef, field_name: str, path: Path) -> Any:
    """The DBC message a profile field names, or a DataError listing the messages there are."""
    try:
        return db.get_message_by_name(ref.message)
    except KeyError:
        names = ", ".join(sorted(m.name for m in db.messages)[:12])
        raise DataError(
            f"DBC file {path} has no message {ref.message!r} (profile field {field_name})",
            hint=f"messages in it: {names}",
        ) from None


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
    return config.refs()


@dataclass(frozen=True)
class ChargerFrames:
    """A charger profile resolved against its DBC: the messages and the raw meaning of values.

    Shared by the driver and the simulated charger node, so both read the DBC the same way.
    """

    db: Any  # cantools database, with the profile's own signals defined in it
    command: Any  # the command message (cantools Message)
    current: Any  # the message carrying the current (and the counter)
    status: Any | None  # the message carrying the status signal, if any
    enable_signal: str
    enable_on: float
    enable_off: float
    command_values: dict[str, float]  # every other signal of the command message
    fault_values: frozenset[float]
    fault_mask: int | None
    status_signal: str | None
    # The battery signal's value at a full battery: 100 when its DBC unit is "%", else 1 (a
    # 0..1 share); None: the profile maps no battery signal
    battery_full: float | None = None

    def battery_share(self, value: float) -> float:
        """The battery signal's value as a 0..1 share."""
        assert self.battery_full is not None
        return value / self.battery_full

    def battery_value(self, share: float) -> float:
        """The battery signal's value of a 0..1 share (what a charger sends)."""
        assert self.battery_full is not None
        return share * self.battery_full

    def command_frame(self, on: bool) -> can.Message:
        """The command frame that enables (``on``) or disables charging."""
        values = dict(self.command_values)
        values[self.enable_signal] = self.enable_on if on else self.enable_off
        data = self.command.encode(values, scaling=True, strict=False)
        return can.Message(
            arbitration_id=self.command.frame_id,
            data=data,
            is_extended_id=self.command.is_extended_frame,
        )

    def is_fault(self, status: float) -> bool:
        """Whether a decoded status value means a fault (the profile's values or mask)."""
        if any(abs(status - v) < 1e-9 for v in self.fault_values):
            return True
        if self.fault_mask is not None and self.status is not None and self.status_signal:
            sig = self.status.get_signal_by_name(self.status_signal)
            raw = round((status - sig.offset) / sig.scale)
            return bool(raw & self.fault_mask)
        return False

    def status_text(self, status: float) -> str:
        """``CHG_State = 3 (fault)``: a status value with its DBC name, for messages."""
        assert self.status is not None and self.status_signal is not None
        sig = self.status.get_signal_by_name(self.status_signal)
        raw = round((status - sig.offset) / sig.scale)
        name = (sig.choices or {}).get(raw)
        return f"{self.status_signal} = {status:g}" + (f" ({name})" if name is not None else "")


def prepare_dbc(config: ChargerConfig) -> ChargerFrames:
    """Load the profile's DBC, define its own signals in it, and resolve every named value.

    Errors name the profile field and the DBC: a missing message or signal, a value name the
    signal's value table does not have, a command message without a cycle time is fine here
    (the driver asks for ``command_period_ms`` then).
    """
    refs = config.refs()
    db = load_dbc(config.dbc, {k: r for k, r in refs.items() if r.layout is None})
    for field_name, ref in refs.items():
        if ref.layout is not None:
            _define_signal(db, ref, field_name, config.dbc)
    command = db.get_message_by_name(config.enable.message)
    current = db.get_message_by_name(config.current.message)
    status = db.get_message_by_name(config.status.message) if config.status is not None else None
    counter = config.counter
    if counter is not None and counter.message != current.name:
        raise DataError(
            f"profile field charger.counter names {counter}, but the current is in {current.name}",
            hint="the rolling counter must be in the message that carries the current",
        )
    enable = command.get_signal_by_name(config.enable.signal)
    on = _physical(enable, config.enable_on, "charger.enable.on", config.dbc)
    off = _physical(enable, config.enable_off, "charger.enable.off", config.dbc)
    values: dict[str, float] = {}
    for sig in command.signals:
        # untouched signals get their DBC start value (GenSigStartValue), else 0
        values[sig.name] = (
            sig.raw_initial * sig.scale + sig.offset if sig.raw_initial is not None else 0.0
        )
    names = {sig.name for sig in command.signals}
    for name, value in config.command.items():
        if name not in names:
            raise DataError(
                f"DBC file {config.dbc}: message {command.name} has no signal {name!r} "
                f"(profile field charger.command.{name})",
                hint=f"signals of {command.name}: {', '.join(sorted(names))}",
            )
        values[name] = _physical(
            command.get_signal_by_name(name), value, f"charger.command.{name}", config.dbc
        )
    del values[enable.name]
    _check_limits(command, config)
    faults: set[float] = set()
    if status is not None and config.status is not None:
        sig = status.get_signal_by_name(config.status.signal)
        faults = {_physical(sig, v, "charger.status.fault", config.dbc) for v in config.fault}
    battery_full = None
    if config.battery is not None:
        sig = db.get_message_by_name(config.battery.message).get_signal_by_name(
            config.battery.signal
        )
        battery_full = 100.0 if (sig.unit or "").strip() == "%" else 1.0
    return ChargerFrames(
        db, command, current, status, enable.name, on, off, values, frozenset(faults),
        config.fault_mask, config.status.signal if config.status is not None else None,
        battery_full,
    )  # fmt: skip


# A command signal in one of these units is a limit the charger will obey (a voltage, a
# current, a power): it must be chosen in the profile, never left at 0 or at a DBC's start
# value (an Elcon-style charger told MaxVoltage=0, MaxCurrent=0 does nothing, or worse).
LIMIT_UNITS = frozenset(
    {
        "v",
        "mv",
        "kv",
        "volt",
        "volts",
        "a",
        "ma",
        "amp",
        "amps",
        "ampere",
        "w",
        "kw",
        "watt",
        "watts",
    }
)


def is_limit(signal: Any) -> bool:
    """Whether a command-frame signal carries an electrical limit (its DBC unit says so)."""
    return str(signal.unit or "").strip().lower() in LIMIT_UNITS


def _check_limits(command: Any, config: ChargerConfig) -> None:
    """Refuse a command frame whose limits the profile does not all set (before any bus opens)."""
    missing = [
        sig
        for sig in command.signals
        if sig.name != config.enable.signal and is_limit(sig) and sig.name not in config.command
    ]
    if not missing:
        return
    first = missing[0]
    ranges = ", ".join(f"{sig.name} ({_range_text(sig)})" for sig in missing)
    raise DataError(
        f"profile field charger.command.{first.name} is not set: signal {command.name}."
        f"{first.name} is a limit the charger obeys, and {len(missing)} of the command frame's "
        f"limits have no value in the profile: {ranges}",
        hint="set each in [charger.command] (e.g. "
        + ", ".join(f"{sig.name} = ..." for sig in missing)
        + ") to what the battery and the coils allow; tropha never sends a limit nobody chose",
    )


def _range_text(signal: Any) -> str:
    lo, hi = signal_range(signal)
    unit = f" {signal.unit}" if signal.unit else ""
    return f"{lo:g}..{hi:g}{unit}"


def cycle_s(given_ms: float | None, message: Any, dbc: Path, profile_field: str) -> float:
    """A message's period: the profile's ``[charger] <profile_field>``, else the DBC's cycle time."""
    if given_ms is not None:
        return given_ms / 1000.0
    if not message.cycle_time:
        raise DataError(
            f"DBC file {dbc}: message {message.name} has no cycle time (GenMsgCycleTime)",
            hint=f"set [charger] {profile_field} in the profile (the charger's manual gives it)",
        )
    return float(message.cycle_time) / 1000.0


def _physical(signal: Any, value: float | str, field_name: str, dbc: Path) -> float:
    """A profile value as the signal's physical value: a number, or a name of its value table.

    A number the signal cannot carry (beyond its bits, or outside the DBC's minimum..maximum)
    is refused here, when the rig opens: sent, it was a traceback from the encoder, or (within
    the bits) a current limit beyond what the DBC allows, on its way to a real charger.
    """
    if not isinstance(value, str):
        return _in_range(signal, float(value), field_name, dbc)
    for raw, name in (signal.choices or {}).items():
        if str(name) == value:
            return float(raw * signal.scale + signal.offset)
    names = ", ".join(f"{n} ({r})" for r, n in (signal.choices or {}).items()) or "none"
    raise DataError(
        f"DBC file {dbc}: signal {signal.name} has no value named {value!r} (profile field {field_name})",
        hint=f"its value names: {names}; or give the number",
    )


def signal_range(signal: Any) -> tuple[float, float]:
    """The physical values a signal can carry: its raw bits, within the DBC's minimum / maximum."""
    bits = signal.length
    raw_lo, raw_hi = (
        (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signal.is_signed else (0, 2**bits - 1)
    )
    lo, hi = sorted((raw_lo * signal.scale + signal.offset, raw_hi * signal.scale + signal.offset))
    if signal.minimum is not None:
        lo = max(lo, float(signal.minimum))
    if signal.maximum is not None:
        hi = min(hi, float(signal.maximum))
    return lo, hi


def _in_range(signal: Any, value: float, field_name: str, dbc: Path) -> float:
    """``value`` if the signal can carry it (its raw bits, the DBC's minimum / maximum)."""
    lo, hi = signal_range(signal)
    if not lo - 1e-9 <= value <= hi + 1e-9:
        unit = f" {signal.unit}" if signal.unit else ""
        raise DataError(
            f"DBC file {dbc}: {field_name} = {value:g} is outside what signal {signal.name} "
            f"carries ({lo:g}..{hi:g}{unit})",
            hint=f"give {field_name} a value in {lo:g}..{hi:g} (in the rig profile, or with --set)",
        )
    return value


def _define_signal(db: Any, ref: SignalRef, field_name: str, dbc: Path) -> None:
    """Put a signal the profile defines into its DBC message, replacing the ones it covers."""
    from cantools.database.can import Signal
    from cantools.database.conversion import BaseConversion
    from cantools.database.utils import sort_signals_by_start_bit

    layout = ref.layout
    assert layout is not None
    message = _message(db, ref, field_name, dbc)
    bits = layout.bits()
    if max(bits) >= 8 * message.length:
        raise DataError(
            f"profile field {field_name}: signal {ref.signal} does not fit in {ref.message} "
            f"({message.length} bytes)",
            hint="check start_bit, length and byte_order against the charger's manual",
        )
    keep = [s for s in message.signals if not bits & _bits(s) and s.name != ref.signal]
    signal = Signal(
        ref.signal, layout.start_bit, layout.length, layout.byte_order, layout.signed,  # type: ignore[arg-type]
        conversion=BaseConversion.factory(scale=layout.scale, offset=layout.offset),
    )  # fmt: skip
    # cantools builds its bit layout from signals in start-bit order, as its loader sorts them
    message.signals[:] = sort_signals_by_start_bit([*keep, signal])
    message.refresh(strict=False)


def _bits(signal: Any) -> set[int]:
    """The frame bits a cantools signal covers (byte * 8 + bit)."""
    return SignalLayout(signal.start, signal.length, signal.byte_order).bits()
