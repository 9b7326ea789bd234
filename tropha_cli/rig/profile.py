"""The rig profile (``rigs/*.toml``): stage, charger and simulator settings, strictly checked.

``parse_profile`` is pure (a dict in, dataclasses out); ``load_profile`` reads the file, applies
``--set`` overrides and resolves the built-in profile ``sim`` (shipped in the package, so
``--rig sim`` works without a clone). Fields are read with :mod:`tropha_cli.config`: unknown and
missing fields are errors naming the field and the file, or the ``--set`` option that gave them.
The ``[charger]`` table is :mod:`tropha_cli.protocols.charger_config`'s. The special port/channel
``sim://`` means "serve the built-in simulator here" (see ``tropha_cli.sim.rig.rig``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from tropha_cli.config import Document, Table, document, load_document
from tropha_cli.config import apply_setting as apply_setting  # noqa: F401 - kept for callers
from tropha_cli.errors import InputError
from tropha_cli.hw.stage_config import StageConfig, parse_stage
from tropha_cli.hw.urls import is_simulated
from tropha_cli.protocols.charger_config import ChargerConfig, parse_charger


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
    command_timeout_ms: float | None = (
        None  # charger stops without a command this long (None: 5 heartbeats)
    )
    line_noise: float = 0.0  # share of GRBL status reports sent with a byte dropped / doubled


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
        return is_simulated(self.stage.port) or is_simulated(self.charger.channel)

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


BUILTIN = Path(__file__).resolve().parent / "builtin"  # profiles shipped in the package
BUILTIN_PROFILES = {"sim": BUILTIN / "sim.toml"}  # --rig NAME for these names
_HINT = "see the profile format in the README (section 'rig'), or rigs/sim.toml"


def resolve_profile(path: Path | str) -> Path:
    """The file of a ``--rig`` value: a path, or the name of a built-in profile (``sim``)."""
    path = Path(path)
    if not path.is_file() and str(path) in BUILTIN_PROFILES:
        return BUILTIN_PROFILES[str(path)]
    return path


def load_profile(path: Path | str, settings: Sequence[str] = ()) -> RigProfile:
    """Read and check a rig profile (a path or ``sim``); ``settings`` are ``--set field=value``.

    A bad value that came from ``--set`` is an InputError naming that option; one in the file
    is a DataError naming the file and the field.
    """
    path = resolve_profile(path)
    doc = load_document(
        path,
        "rig profile",
        settings,
        hint=_HINT,
        missing_hint="pass --rig sim (the built-in simulator) or the path of your rig's .toml",
    )
    profile = _parse(doc, hashlib.sha256(doc.raw).hexdigest())
    return replace(profile, overrides=tuple(settings))


def parse_profile(data: Mapping[str, Any], source: Path, sha256: str = "") -> RigProfile:
    """Check a decoded profile and build the dataclasses; errors name the field and the file."""
    return _parse(document(data, str(source), "rig profile", _HINT), sha256)


def _parse(doc: Document, sha256: str) -> RigProfile:
    source = Path(doc.source)
    top = doc.root()
    name = top.get("name", str, source.stem)
    stage = parse_stage(top.table("stage"))
    charger = parse_charger(top.table("charger"), source.parent)
    sim = _parse_sim(top.table("sim", default={}))
    top.done()
    return RigProfile(source, name, sha256, stage, charger, sim)


def _coil(t: Table, default: CoilConfig) -> CoilConfig:
    coil = CoilConfig(
        turns=t.integer("turns", default.turns),
        inner_radius_mm=t.positive("inner_radius_mm", default.inner_radius_mm),
        outer_radius_mm=t.positive("outer_radius_mm", default.outer_radius_mm),
        layers=t.integer("layers", default.layers),
        layer_pitch_mm=t.positive("layer_pitch_mm", default.layer_pitch_mm, allow_zero=True),
        wire_radius_mm=t.positive("wire_radius_mm", default.wire_radius_mm),
    )
    if coil.turns < 1 or coil.layers < 1 or coil.outer_radius_mm < coil.inner_radius_mm:
        raise t.error(None, f"[{t.name}] needs turns >= 1, layers >= 1, outer >= inner radius")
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


def _parse_sim(t: Table) -> SimConfig:
    sim = SimConfig(
        time_scale=t.positive("time_scale", 1.0),
        seed=t.integer("seed", 0),
        boot_alarm=t.get("boot_alarm", bool, False),
        max_rate_mm_min=t.positive("max_rate_mm_min", 3000.0),
        accel_mm_s2=t.positive("accel_mm_s2", 500.0),
        tx=_coil(t.table("tx_coil", default={}), DEFAULT_COIL),
        rx=_coil(t.table("rx_coil", default={}), DEFAULT_COIL),
        pivot_mm=t.number("pivot_mm", 0.0),
        threshold_k=t.positive("threshold_k", 0.05),
        full_k=t.positive("full_k", 0.25),
        current_limit_a=t.positive("current_limit_a", 0.5),
        voltage_v=t.positive("voltage_v", 4.2),
        noise_a=t.positive("noise_a", 0.002, allow_zero=True),
        frame_period_ms=t.optional_positive("frame_period_ms"),
        command_timeout_ms=t.optional_positive("command_timeout_ms"),
        line_noise=t.positive("line_noise", 0.0, allow_zero=True),
    )
    if sim.line_noise > 1.0:
        raise t.error("line_noise", f"field '{t.field('line_noise')}' is a share of reports, 0..1")
    t.done()
    return sim
