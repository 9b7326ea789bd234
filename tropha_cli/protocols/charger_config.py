"""The charger's configuration (a profile's ``[charger]`` table): bus, DBC, signals, command values.

Pure: :func:`parse_charger` reads a :class:`~tropha_cli.config.Table` into a :class:`ChargerConfig`;
the DBC itself is loaded and checked against it by ``tropha_cli.hw.charger``. The rig profile, the
docking procedure and a transmitter profile all read their ``[charger]`` table with it::

    [charger]
    interface = "slcan"                     # any python-can interface
    channel = "/dev/ttyACM0"
    bitrate = 500000
    dbc = "charger.dbc"                     # relative to the profile
    command_period_ms = 100                 # heartbeat while charging (default: the DBC's GenMsgCycleTime)
    period_ms = 100                         # the charger's status period (default: the DBC's)
    stale_periods = 5
    enable = { message = "CTL", signal = "EN", on = 1, off = 0 }   # on/off: a number or a DBC value name
    current = { message = "ACT", signal = "I_OUT" }
    status = { message = "ST", signal = "ERR", fault = [1] }       # or fault_mask = 7 (any bit set)
    [charger.command]                       # every other signal of the command message
    V_MAX = 54.6                            # physical units of the DBC, or a DBC value name
    I_MAX = 2.0

A signal the DBC lacks, or names ambiguously (real DBCs fill gaps with many signals all called
``Blank``), is defined in the reference itself with ``start_bit``, ``length`` and ``byte_order``
(DBC conventions: the start bit of a big-endian signal is its most significant bit), plus
optional ``signed``, ``scale``, ``offset``; it replaces the DBC signals whose bits it covers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tropha_cli.config import Table

BYTE_ORDERS = ("little_endian", "big_endian")
SIGNAL_FIELDS = ("voltage", "status", "counter", "battery")  # optional, besides enable and current

Value = float | str  # a physical value, or the name of one in the DBC's value table


@dataclass(frozen=True)
class SignalLayout:
    """Where a signal sits in its frame, for signals the profile defines itself."""

    start_bit: int
    length: int
    byte_order: str  # "little_endian" (Intel) or "big_endian" (Motorola)
    signed: bool = False
    scale: float = 1.0
    offset: float = 0.0

    def bits(self) -> set[int]:
        """The frame bits it covers, as byte * 8 + bit (bit 0 = least significant)."""
        if self.byte_order == "little_endian":
            return set(range(self.start_bit, self.start_bit + self.length))
        out, pos = set(), self.start_bit
        for _ in range(self.length):  # Motorola: from the MSB down, then into the next byte
            out.add(pos)
            pos = pos + 15 if pos % 8 == 0 else pos - 1
        return out


@dataclass(frozen=True)
class SignalRef:
    """A signal inside a DBC message (or defined by the profile, with ``layout``)."""

    message: str
    signal: str
    layout: SignalLayout | None = None

    def __str__(self) -> str:
        return f"{self.message}.{self.signal}"


@dataclass(frozen=True)
class ChargerConfig:
    """The charger on a CAN bus, decoded with a DBC."""

    interface: str
    channel: str
    bitrate: int
    dbc: Path
    enable: SignalRef
    current: SignalRef
    voltage: SignalRef | None = None
    status: SignalRef | None = None
    counter: SignalRef | None = None  # a rolling counter in the status frame: counts lost frames
    # The receiver battery's state of charge, in % when its DBC unit is "%", else a 0..1 share
    # (--charge-until 80% reads it)
    battery: SignalRef | None = None
    enable_on: Value = 1  # the enable signal's value that starts charging
    enable_off: Value = 0  # ... and that stops it (chargers exist whose start value is 0)
    command: dict[str, Value] = field(default_factory=dict)  # other command signals' values
    command_period_ms: float | None = None  # heartbeat period (None: the DBC's cycle time)
    fault: tuple[Value, ...] = ()  # status values that mean a fault
    fault_mask: int | None = None  # or: any of these status bits set means a fault
    period_ms: float | None = None  # expected period of the status frames (None: the DBC's)
    stale_periods: float = 5.0  # no frame within this many periods = stale
    options: dict[str, Any] = field(default_factory=dict)  # passed to can.Bus as they are

    def refs(self) -> dict[str, SignalRef]:
        """The signal references by profile field name (``charger.current`` ...)."""
        refs = {"charger.enable": self.enable, "charger.current": self.current}
        for name in SIGNAL_FIELDS:
            ref = getattr(self, name)
            if ref is not None:
                refs[f"charger.{name}"] = ref
        return refs


def parse_charger(t: Table, base: Path) -> ChargerConfig:
    """Read a ``[charger]`` table; a relative ``dbc`` is taken relative to ``base`` (the profile's folder)."""
    interface = t.get("interface", str)
    channel = t.get("channel", str)
    bitrate = t.integer("bitrate", 500000, minimum=1)
    dbc = Path(t.get("dbc", str))
    if not dbc.is_absolute():
        dbc = base / dbc  # relative to the profile, so a rig folder moves as one
    enable_t = t.table("enable")
    enable = _signal(enable_t)
    on = _value(enable_t, "on", 1)
    off = _value(enable_t, "off", 0)
    if on == off:
        raise enable_t.error(
            "off", f"fields '{enable_t.field('on')}' and '{enable_t.field('off')}' are both {on!r}"
        )
    enable_t.done()
    current = _required(t, "current")
    voltage = _optional(t, "voltage")
    counter = _optional(t, "counter")
    battery = _optional(t, "battery")
    status: SignalRef | None = None
    fault: tuple[Value, ...] = ()
    fault_mask: int | None = None
    if "status" in t:
        st = t.table("status")
        status = _signal(st)
        fault = tuple(_values(st, "fault"))
        fault_mask = st.integer("fault_mask", None, minimum=1)
        st.done()
    command_t = t.table("command", default={})
    command: dict[str, Value] = {}
    for key in command_t.keys():
        if key == enable.signal:
            raise command_t.error(
                key,
                f"field '{command_t.field(key)}' is the enable signal; set it with enable.on / enable.off",
            )
        command[key] = _value(command_t, key)
    command_t.done()
    cfg = ChargerConfig(
        interface=interface,
        channel=channel,
        bitrate=bitrate,
        dbc=dbc,
        enable=enable,
        current=current,
        voltage=voltage,
        status=status,
        counter=counter,
        battery=battery,
        enable_on=on,
        enable_off=off,
        command=command,
        command_period_ms=t.optional_positive("command_period_ms"),
        fault=fault,
        fault_mask=fault_mask,
        period_ms=t.optional_positive("period_ms"),
        stale_periods=t.positive("stale_periods", 5.0),
        options=_options(t.table("options", default={})),
    )
    t.done()
    return cfg


def _required(t: Table, key: str) -> SignalRef:
    s = t.table(key)
    ref = _signal(s)
    s.done()
    return ref


def _optional(t: Table, key: str) -> SignalRef | None:
    if key not in t:
        t.used.add(key)
        return None
    return _required(t, key)


def _signal(s: Table) -> SignalRef:
    """``{ message, signal }``, optionally with a layout (the caller calls ``done``)."""
    message, signal = s.get("message", str), s.get("signal", str)
    layout = None
    if "start_bit" in s or "length" in s:
        start = s.integer("start_bit", minimum=0)
        length = s.integer("length", minimum=1)
        order = s.get("byte_order", str, "little_endian")
        if order not in BYTE_ORDERS:
            raise s.error(
                "byte_order",
                f"field '{s.field('byte_order')}' is {order!r}, not one of {', '.join(BYTE_ORDERS)}",
            )
        layout = SignalLayout(
            start,
            length,
            order,
            s.get("signed", bool, False),
            s.number("scale", 1.0),
            s.number("offset", 0.0),
        )
        if layout.scale == 0:
            raise s.error("scale", f"field '{s.field('scale')}' must not be zero")
        if max(layout.bits()) >= 64 or min(layout.bits()) < 0:
            raise s.error("start_bit", f"signal {message}.{signal} does not fit in an 8-byte frame")
    return SignalRef(message, signal, layout)


def _value(t: Table, key: str, default: Any = ...) -> Value:
    """A signal value: a number, or a string naming a value of the DBC's value table."""
    if default is not ... and key not in t:
        t.used.add(key)
        return default  # type: ignore[no-any-return]
    value = t.get(key, (float, str))
    return value  # type: ignore[no-any-return]


def _values(t: Table, key: str) -> list[Value]:
    value = t.raw(key, [])
    items = value if isinstance(value, list) else [value]
    for item in items:
        if isinstance(item, bool) or not isinstance(item, (int, float, str)):
            raise t.error(
                key,
                f"field '{t.field(key)}' must be a value or a list of values (numbers or DBC value names), not {value!r}",
            )
    return [float(v) if isinstance(v, int) else v for v in items]


def _options(t: Table) -> dict[str, Any]:
    for key, value in t.data.items():
        if not isinstance(value, (str, int, float, bool)):
            raise t.error(key, f"field '{t.field(key)}' must be a string, number or boolean")
    return t.rest()
