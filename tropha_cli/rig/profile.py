"""The rig profile (``rigs/*.toml``): stage, charger and simulator settings, strictly checked.

``parse_profile`` is pure (a dict in, dataclasses out); ``load_profile`` reads the file. Unknown
and missing fields are errors that name the field and the file. The special port/channel
``sim://`` means "serve the built-in simulator here" (see ``tropha_cli.sim.rig.rig``).
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from tropha_cli.errors import DataError, InputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

SIM_URL = "sim://"
DOFS = ("lateral_mm", "yaw_deg", "gap_mm")  # the three degrees of freedom of the coil pair
DOF_KEYS = {"lateral": "lateral_mm", "yaw": "yaw_deg", "gap": "gap_mm"}  # profile name -> dof
GRBL_AXES = ("X", "Y", "Z")  # Grbl 1.1 has three axes (interface.md)

Pose = dict[str, float]  # dof name (``lateral_mm``, ``yaw_deg``, ``gap_mm``) -> value


@dataclass(frozen=True)
class AxisMap:
    """How one degree of freedom maps onto a controller axis: machine = origin + scale * value."""

    dof: str
    axis: str
    origin: float  # machine coordinate (controller units) where the dof is zero
    scale: float  # controller units per dof unit (mm per mm, or "mm" per degree on a rotary)
    min: float
    max: float
    feed_per_min: float  # controller units per minute for this axis' moves

    def to_machine(self, value: float) -> float:
        """Machine coordinate of a dof value."""
        return self.origin + self.scale * value

    def from_machine(self, machine: float) -> float:
        """Dof value of a machine coordinate."""
        return (machine - self.origin) / self.scale

    def unit(self) -> str:
        """``mm`` or ``deg``, from the dof name."""
        return self.dof.rsplit("_", 1)[1]


@dataclass(frozen=True)
class StageConfig:
    """The motorised stage: a GRBL 1.1 controller on a serial port."""

    port: str
    baud: int
    axes: dict[str, AxisMap]  # dof -> mapping; dofs without an axis are fixed
    homing: bool
    settle_ms: float
    status_poll_hz: float
    connect_timeout_s: float
    move_timeout_s: float
    home_timeout_s: float
    park: Pose  # where the stage goes after a run or on Ctrl-C ({} = stay)
    fixed: Pose  # values of dofs that no axis moves (e.g. a gap set by hand)


@dataclass(frozen=True)
class SignalRef:
    """A signal inside a DBC message."""

    message: str
    signal: str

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
    voltage: SignalRef | None
    status: SignalRef | None
    counter: SignalRef | None  # a rolling counter in the status frame: counts lost frames
    current_limit: SignalRef | None
    current_limit_a: float | None
    period_ms: float | None  # expected period of the current message (None: the DBC's cycle time)
    stale_periods: float  # no frame within this many periods = stale
    options: dict[str, Any]  # passed to can.Bus as they are (interface-specific arguments)


@dataclass(frozen=True)
class CoilConfig:
    """A circular multi-turn coil: ``turns`` filaments from ``inner_radius_mm`` outwards."""

    turns: int
    inner_radius_mm: float
    outer_radius_mm: float
    layers: int
    layer_pitch_mm: float
    wire_radius_mm: float


@dataclass(frozen=True)
class SimConfig:
    """The built-in rig simulator: machine speed, coil pair and charger model."""

    time_scale: float  # simulated seconds per real second (motion only)
    seed: int
    boot_alarm: bool  # boot in Alarm like firmware with homing switches (else already homed)
    max_rate_mm_min: float
    accel_mm_s2: float
    tx: CoilConfig
    rx: CoilConfig
    pivot_mm: float  # yaw pivot behind the receiver coil's centre, along its axis
    threshold_k: float  # no power below this coupling factor
    full_k: float  # coupling at which the receiver would draw current_limit_a
    current_limit_a: float
    voltage_v: float
    noise_a: float
    frame_period_ms: float | None  # status frame period; None: the DBC's cycle time


@dataclass(frozen=True)
class RigProfile:
    """A whole rig profile, with where it came from."""

    path: Path
    name: str
    sha256: str
    stage: StageConfig
    charger: ChargerConfig
    sim: SimConfig
    overrides: tuple[str, ...] = ()  # what the command line changed: "field=value", in order

    @property
    def simulated(self) -> bool:
        """Whether any part of the rig is the built-in simulator."""
        return self.stage.port == SIM_URL or self.charger.channel == SIM_URL

    def with_overrides(self, **overrides: Any) -> RigProfile:
        """A copy with command-line overrides (``stage_port``, ``can_interface`` ...) applied."""
        stage, charger = self.stage, self.charger
        changed = list(self.overrides)
        mapping = {
            "stage_port": ("stage", "port"),
            "stage_baud": ("stage", "baud"),
            "settle_ms": ("stage", "settle_ms"),
            "can_interface": ("charger", "interface"),
            "can_channel": ("charger", "channel"),
            "can_bitrate": ("charger", "bitrate"),
            "dbc": ("charger", "dbc"),
        }
        for key, value in overrides.items():
            if value is None:
                continue
            if key not in mapping:
                raise InputError(f"no profile field to override with --{key.replace('_', '-')}")
            part, name = mapping[key]
            changed.append(f"{part}.{name}={value}")
            if name == "dbc":
                value = Path(value)
            if part == "stage":
                stage = replace(stage, **{name: value})
            else:
                charger = replace(charger, **{name: value})
        return replace(self, stage=stage, charger=charger, overrides=tuple(changed))


def load_profile(path: Path, settings: Sequence[str] = ()) -> RigProfile:
    """Read and check a rig profile file; ``settings`` are ``--set field=value`` overrides."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(
            f"rig profile {path} not found",
            hint="pass --rig rigs/sim.toml or the path of your rig's .toml",
        ) from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise DataError(f"rig profile {path} is not valid TOML: {err}") from err
    for item in settings:
        apply_setting(data, item)
    profile = parse_profile(data, path, hashlib.sha256(raw).hexdigest())
    return replace(profile, overrides=tuple(settings))


def apply_setting(data: dict[str, Any], item: str) -> None:
    """Apply ``stage.settle_ms=50`` (a dotted field, a TOML value or a bare string) to ``data``."""
    key, sep, text = item.partition("=")
    parts = [p.strip() for p in key.split(".")]
    if not sep or not all(parts):
        raise InputError(f"--set {item!r} is not FIELD=VALUE", hint="e.g. --set stage.settle_ms=50")
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()  # a bare word: a string, as on a command line
    table = data
    for part in parts[:-1]:
        nxt = table.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise InputError(f"--set {item!r}: '{part}' is a value, not a table")
        table = nxt
    table[parts[-1]] = value


class _Table:
    """A TOML table being read: takes fields by name, then complains about leftovers."""

    def __init__(self, data: Any, where: str, source: Path) -> None:
        if not isinstance(data, Mapping):
            raise DataError(f"{source}: [{where}] must be a table", hint=_HINT)
        self.data = dict(data)
        self.where = where
        self.source = source
        self.used: set[str] = set()

    def _field(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def get(self, key: str, kind: type | tuple[type, ...], default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise DataError(f"{self.source}: missing field '{self._field(key)}'", hint=_HINT)
            return default
        value = self.data[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            names = " or ".join(k.__name__ for k in kinds)
            raise DataError(
                f"{self.source}: field '{self._field(key)}' must be {names}, not {value!r}",
                hint=_HINT,
            )
        return value

    def optional_positive(self, key: str) -> float | None:
        if key not in self.data:
            self.used.add(key)
            return None
        return self.positive(key)

    def positive(self, key: str, default: Any = ..., allow_zero: bool = False) -> float:
        value = self.get(key, float, default)
        if value < 0 or (value == 0 and not allow_zero):
            raise DataError(
                f"{self.source}: field '{self._field(key)}' must be positive, not {value}"
            )
        return float(value)

    def table(self, key: str, default: Any = ...) -> _Table:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise DataError(f"{self.source}: missing table [{self._field(key)}]", hint=_HINT)
            return _Table({}, self._field(key), self.source)
        return _Table(self.data[key], self._field(key), self.source)

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise DataError(
                f"{self.source}: unknown field '{self._field(unknown[0])}'",
                hint=f"known fields of [{self.where or 'top level'}]: {', '.join(sorted(self.used))}",
            )


_HINT = "see the profile format in the README (section 'rig'), or rigs/sim.toml"


def parse_profile(data: Mapping[str, Any], source: Path, sha256: str = "") -> RigProfile:
    """Check a decoded profile and build the dataclasses; errors name the field and the file."""
    top = _Table(data, "", source)
    name = top.get("name", str, source.stem)
    stage = _parse_stage(top.table("stage"), source)
    charger = _parse_charger(top.table("charger"), source)
    sim = _parse_sim(top.table("sim", default={}))
    top.done()
    return RigProfile(Path(source), name, sha256, stage, charger, sim)


def _parse_stage(t: _Table, source: Path) -> StageConfig:
    port = t.get("port", str)
    baud = t.get("baud", int, 115200)
    homing = t.get("homing", bool)
    settle_ms = t.positive("settle_ms", 200.0, allow_zero=True)
    poll_hz = t.positive("status_poll_hz", 10.0)  # Grbl asks for <= 5..10 Hz on AVR boards
    connect_s = t.positive("connect_timeout_s", 5.0)
    move_s = t.positive("move_timeout_s", 60.0)
    home_s = t.positive("home_timeout_s", 120.0)
    default_feed = t.positive("feed_per_min", 1000.0)
    axes_t = t.table("axes")
    axes: dict[str, AxisMap] = {}
    used_letters: dict[str, str] = {}
    for key in list(axes_t.data):
        if key not in DOF_KEYS:  # let done() report it, with the known names as the hint
            axes_t.used.update(DOF_KEYS)
            axes_t.done()
        a = axes_t.table(key)
        dof = DOF_KEYS[key]
        letter = a.get("axis", str).upper()
        if letter not in GRBL_AXES:
            raise DataError(
                f"{source}: field 'stage.axes.{key}.axis' is {letter!r}; GRBL 1.1 has axes X, Y, Z",
                hint="map the rotary stage onto one of X, Y, Z (its units are then degrees)",
            )
        if letter in used_letters:
            raise DataError(
                f"{source}: field 'stage.axes.{key}.axis' uses {letter}, already used by {used_letters[letter]}"
            )
        used_letters[letter] = key
        scale = a.get("scale", float, 1.0)
        if scale == 0:
            raise DataError(f"{source}: field 'stage.axes.{key}.scale' must not be zero")
        lo, hi = a.get("min", float), a.get("max", float)
        if lo > hi:
            raise DataError(f"{source}: field 'stage.axes.{key}.min' ({lo}) is above max ({hi})")
        feed = a.positive("feed_per_min", default_feed)
        axes[dof] = AxisMap(dof, letter, a.get("origin", float), scale, lo, hi, feed)
        a.done()
    if not axes:
        raise DataError(f"{source}: [stage.axes] maps no degree of freedom", hint=_HINT)
    fixed_t = t.table("fixed", default={})
    fixed = _pose_table(fixed_t, source)
    for dof in fixed:
        if dof in axes:
            raise DataError(
                f"{source}: field 'stage.fixed.{dof.split('_')[0]}' is moved by an axis"
            )
    park = _pose_table(t.table("park", default={}), source)
    t.done()
    cfg = StageConfig(
        port, baud, axes, homing, settle_ms, poll_hz, connect_s, move_s, home_s, park, fixed
    )
    for dof, value in park.items():
        if dof in axes:
            _check_in_range(axes[dof], value, f"{source}: field 'stage.park.{dof.split('_')[0]}'")
    return cfg


def _pose_table(t: _Table, source: Path) -> Pose:
    pose: Pose = {}
    for key in list(t.data):
        if key not in DOF_KEYS:
            t.used.update(DOF_KEYS)
            t.done()
        pose[DOF_KEYS[key]] = t.get(key, float)
    t.done()
    return pose


def _signal(t: _Table, key: str, required: bool = True) -> SignalRef | None:
    if key not in t.data and not required:
        t.used.add(key)
        return None
    s = t.table(key)
    ref = SignalRef(s.get("message", str), s.get("signal", str))
    s.done()
    return ref


def _parse_charger(t: _Table, source: Path) -> ChargerConfig:
    interface = t.get("interface", str)
    channel = t.get("channel", str)
    bitrate = t.get("bitrate", int, 500000)
    dbc_text = t.get("dbc", str)
    dbc = Path(dbc_text)
    if not dbc.is_absolute():
        dbc = Path(source).parent / dbc  # relative to the profile, so a rig folder moves as one
    enable = _signal(t, "enable")
    current = _signal(t, "current")
    assert enable is not None and current is not None
    cfg = ChargerConfig(
        interface=interface,
        channel=channel,
        bitrate=bitrate,
        dbc=dbc,
        enable=enable,
        current=current,
        voltage=_signal(t, "voltage", required=False),
        status=_signal(t, "status", required=False),
        counter=_signal(t, "counter", required=False),
        current_limit=_signal(t, "current_limit", required=False),
        current_limit_a=t.optional_positive("current_limit_a"),
        period_ms=t.optional_positive("period_ms"),
        stale_periods=t.positive("stale_periods", 5.0),
        options=_options(t.table("options", default={})),
    )
    t.done()
    return cfg


def _options(t: _Table) -> dict[str, Any]:
    for key, value in t.data.items():
        if not isinstance(value, (str, int, float, bool)):
            raise DataError(
                f"{t.source}: field '{t.where}.{key}' must be a string, number or boolean"
            )
    t.used.update(t.data)
    return dict(t.data)


def _coil(t: _Table, default: CoilConfig) -> CoilConfig:
    coil = CoilConfig(
        turns=t.get("turns", int, default.turns),
        inner_radius_mm=t.positive("inner_radius_mm", default.inner_radius_mm),
        outer_radius_mm=t.positive("outer_radius_mm", default.outer_radius_mm),
        layers=t.get("layers", int, default.layers),
        layer_pitch_mm=t.positive("layer_pitch_mm", default.layer_pitch_mm, allow_zero=True),
        wire_radius_mm=t.positive("wire_radius_mm", default.wire_radius_mm),
    )
    if coil.turns < 1 or coil.layers < 1 or coil.outer_radius_mm < coil.inner_radius_mm:
        raise DataError(
            f"{t.source}: [{t.where}] needs turns >= 1, layers >= 1, outer >= inner radius"
        )
    t.done()
    return coil


# A Qi-like receiver/transmitter pair (about 40 mm across); the paper does not give its coils.
DEFAULT_COIL = CoilConfig(
    turns=10,
    inner_radius_mm=10.0,
    outer_radius_mm=20.0,
    layers=1,
    layer_pitch_mm=0.0,
    wire_radius_mm=0.4,
)


def _parse_sim(t: _Table) -> SimConfig:
    sim = SimConfig(
        time_scale=t.positive("time_scale", 1.0),
        seed=t.get("seed", int, 0),
        boot_alarm=t.get("boot_alarm", bool, False),
        max_rate_mm_min=t.positive("max_rate_mm_min", 3000.0),
        accel_mm_s2=t.positive("accel_mm_s2", 500.0),
        tx=_coil(t.table("tx_coil", default={}), DEFAULT_COIL),
        rx=_coil(t.table("rx_coil", default={}), DEFAULT_COIL),
        pivot_mm=t.get("pivot_mm", float, 0.0),
        threshold_k=t.positive("threshold_k", 0.05),
        full_k=t.positive("full_k", 0.25),
        current_limit_a=t.positive("current_limit_a", 0.5),
        voltage_v=t.positive("voltage_v", 4.2),
        noise_a=t.positive("noise_a", 0.002, allow_zero=True),
        frame_period_ms=t.optional_positive("frame_period_ms"),
    )
    t.done()
    return sim


def _check_in_range(axis: AxisMap, value: float, what: str) -> None:
    if not axis.min - 1e-9 <= value <= axis.max + 1e-9:
        raise InputError(
            f"{what} = {value:g} {axis.unit()} is outside the soft limits {axis.min:g} .. {axis.max:g}",
        )


def check_pose(stage: StageConfig, pose: Mapping[str, float], what: str = "target") -> None:
    """Raise InputError if a pose asks for a dof outside its soft limits or one no axis moves."""
    for dof, value in pose.items():
        if dof not in DOFS:
            raise InputError(f"{what}: unknown degree of freedom {dof!r}")
        axis = stage.axes.get(dof)
        if axis is None:
            fixed = stage.fixed.get(dof)
            if fixed is not None and abs(fixed - value) < 1e-9:
                continue
            raise InputError(
                f"{what}: {dof} = {value:g} but no stage axis moves {dof.split('_')[0]}",
                hint=f"map it under [stage.axes.{dof.split('_')[0]}] in the rig profile, or leave the option out",
            )
        _check_in_range(axis, value, f"{what} {dof}")
