"""The transmitter profile: the robot that docks, as ``tropha dock --live`` drives it.

One TOML file (beside the rig profiles in ``rigs/``; the same strict reader and ``--set``
overrides) names every part, each swappable for a real device by changing one field:

- ``[base]``: the Create 2 base (``tropha_cli.hw.create2``; ``port = "sim://"``: its simulator);
- ``[camera]``: ``source`` (a device index, a video file, a stream URL, or ``"sim://"``: the
  simulated world's rendered camera), ``camera_file`` and ``mount``;
- ``[charger]``: the transmitter's charger over CAN, as in a rig profile (``channel = "sim://"``:
  the charger node behind an SLCAN adapter on a pty, its current from the coil physics);
- ``[dock]``: the ``bank``, the dock reference of each robot type (``[dock.refs]``), where the
  transmitter coil is (``coil_x_mm`` ahead of the base centre) and the coils' ``gap_mm``;
  optional ``threshold``, ``min_views``, ``side_odds`` and ``retries`` for the procedure;
- ``[sim]``: for the simulated parts only: the receiver type, its start distance and viewpoint,
  the seed (how fast the simulated base runs is its ``[base.sim] time_scale``).

Relative paths are taken relative to the profile's folder.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tropha_cli.config import Table, load_document
from tropha_cli.hw.create2 import BaseConfig, parse_base_table
from tropha_cli.hw.urls import is_simulated
from tropha_cli.protocols.charger_config import ChargerConfig, parse_charger

_HINT = "see the README, 'Live docking: tropha dock --live', for the transmitter profile's fields"


@dataclass(frozen=True)
class CameraConfig:
    """Where frames come from, the camera file of that camera, and how it sits on the base."""

    source: str
    camera_file: Path
    mount_file: Path
    timeout_s: float


@dataclass(frozen=True)
class DockFiles:
    """The bank and dock references the procedure uses, and the transmitter's coil."""

    bank: Path
    refs: dict[str, Path]
    coil_x_m: float
    gap_m: float
    threshold: float | None
    min_views: int | None
    retries: int | None
    min_side_odds: float | None = None
    centre_on_plateau: bool | None = None  # --centre-on-plateau for this robot


@dataclass(frozen=True)
class WorldSetup:
    """The simulated world behind ``sim://`` parts: which receiver, from where."""

    receiver: str
    seed: int
    start_distance_m: float
    start_view_deg: float | None
    # "random": 0.5-1.5 m at a bearing (docking trials); "staging": 0.4 m in front of the
    # receiver's marker, facing it (where the calibration commands start); "docked": the coils
    # face to face (where `dock --live --undock` starts when the world is simulated).
    start: str = "random"


@dataclass(frozen=True)
class TransmitterProfile:
    """A whole transmitter profile, with where it came from."""

    name: str
    source: Path
    sha256: str
    base: BaseConfig
    camera: CameraConfig
    charger: ChargerConfig
    dock: DockFiles
    sim: WorldSetup
    overrides: tuple[str, ...] = ()

    @property
    def simulated_parts(self) -> list[str]:
        """The parts served by simulators (``sim://``)."""
        parts = []
        if is_simulated(self.base.port):
            parts.append("base")
        if is_simulated(self.camera.source):
            parts.append("camera")
        if is_simulated(self.charger.channel):
            parts.append("charger")
        return parts

    def input_files(self) -> dict[str, Path]:
        """Every file the procedure reads, by role (for the log's hashes and attachments)."""
        files = {
            "bank": self.dock.bank,
            "camera_file": self.camera.camera_file,
            "mount": self.camera.mount_file,
            "profile": self.source,
        }
        files.update({f"ref:{name}": path for name, path in self.dock.refs.items()})
        return files


def load_transmitter_profile(path: Path, settings: tuple[str, ...] = ()) -> TransmitterProfile:
    """Read and check a transmitter profile; errors name the file (or ``--set``) and the field."""
    doc = load_document(
        Path(path), "transmitter profile", settings, hint=_HINT,
        missing_hint="pass --profile rigs/transmitter-sim.toml (every part simulated)",
    )  # fmt: skip
    folder = Path(doc.source).parent
    top = doc.root()
    name = top.get("name", str, Path(doc.source).stem)
    base = parse_base_table(top.table("base"))
    camera = _camera(top.table("camera"), folder)
    charger = parse_charger(top.table("charger"), folder)
    dock = _dock(top.table("dock"), folder)
    sim = _sim(top.table("sim", default={}))
    top.done()
    return TransmitterProfile(
        name, Path(doc.source), hashlib.sha256(doc.raw).hexdigest(), base, camera, charger, dock,
        sim, tuple(settings),
    )  # fmt: skip


def _path(t: Table, key: str, folder: Path) -> Path:
    value = Path(t.get(key, str))
    return value if value.is_absolute() else folder / value


def _camera(t: Table, folder: Path) -> CameraConfig:
    out = CameraConfig(
        source=str(t.get("source", (str, int))),
        camera_file=_path(t, "camera_file", folder),
        mount_file=_path(t, "mount", folder),
        timeout_s=t.positive("timeout_s", 1.0),
    )
    t.done()
    return out


def _dock(t: Table, folder: Path) -> DockFiles:
    refs_table = t.table("refs")
    refs = {name: _path(refs_table, name, folder) for name in refs_table.keys()}
    refs_table.done()
    if not refs:
        raise t.error("refs", "[dock.refs] names no dock reference", 'add ROBOT = "ref.toml" lines')
    threshold = t.number("threshold", None)
    if threshold is not None and not threshold >= 1.0:
        raise t.error("threshold", f"must be >= 1 (a degree of belief), not {threshold:g}")
    out = DockFiles(
        bank=_path(t, "bank", folder),
        refs=refs,
        coil_x_m=t.number("coil_x_mm") / 1000,
        gap_m=t.positive("gap_mm", allow_zero=True) / 1000,
        threshold=threshold,
        min_views=t.integer("min_views", None, minimum=1),
        retries=t.integer("retries", None, minimum=0),
        min_side_odds=t.positive("side_odds", None, allow_zero=True),
        centre_on_plateau=t.get("centre_on_plateau", bool, None),
    )
    t.done()
    return out


def _sim(t: Table) -> WorldSetup:
    view: Any = t.number("start_view_deg", None)
    if view is not None and not 0.0 <= view < 360.0:
        raise t.error("start_view_deg", f"must be within 0..360 degrees, not {view:g}")
    out = WorldSetup(
        receiver=t.get("receiver", str, "R1"),
        seed=t.integer("seed", 0),
        start_distance_m=t.positive("start_distance_m", 1.0),
        start_view_deg=view,
        start=t.get("start", str, "random"),
    )
    if out.start not in ("random", "staging", "docked"):
        raise t.error("start", f"must be 'random', 'staging' or 'docked', not {out.start!r}")
    t.done()
    return out
