"""Read a world folder written by ``tropha sim prepare``: its bank, dock references, camera, mount.

I/O at the edge: the files are read and checked here, the docking context is built from them
with the same function the live robot's profile uses (``dock.setup.make_context``).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from tropha_cli.bank.model import Bank
from tropha_cli.bank.store import load_bank
from tropha_cli.config import Table, read_document
from tropha_cli.dock.procedure.reference import DockReference
from tropha_cli.dock.run.files import load_reference
from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.mount_file import load_mount_file
from tropha_cli.sim.world.prepare import WORLD_FORMAT, WORLD_VERSION
from tropha_cli.vision.camera import CameraModel
from tropha_cli.vision.camera_file import load_camera_file


@dataclass(frozen=True)
class WorldFiles:
    """What a world folder holds, loaded, with the path and SHA-256 of each file it came from."""

    folder: Path
    bank: Bank
    references: dict[str, DockReference]
    camera: CameraModel
    mount: CameraMount
    coil_x_m: float
    gap_m: float
    files: dict[str, tuple[Path, str]]  # role -> (path, sha256)


def sha256_of(path: Path) -> str:
    """The SHA-256 of a file's bytes (what a log records of each input)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def load_world(folder: Path) -> WorldFiles:
    """Load ``folder/world.toml`` and what it names; DataError naming the file and the fix."""
    folder = Path(folder)
    path = folder / "world.toml"
    if not path.is_file():
        raise DataError(
            f"{folder} is not a simulated world (no world.toml)",
            hint=f"make one with 'tropha sim prepare {folder}'",
        )
    again = f"prepare it again with 'tropha sim prepare {folder}'"
    top = read_document(path, "world file", hint=again).root()
    if top.get("format", str, "") != WORLD_FORMAT:
        raise top.error("format", f"{path} is not a tropha world file", again)
    version = top.get("version", int)
    if version != WORLD_VERSION:
        raise top.error(
            "version",
            f"{path} is world version {version}; this tropha reads version {WORLD_VERSION} "
            f"(written by tropha {top.get('tropha_version', str, '?')})",
            again,
        )
    top.get("tropha_version", str, "")
    files: dict[str, tuple[Path, str]] = {}

    def named(t: Table, key: str, role: str) -> Path:
        p = folder / t.get(key, str)
        if not p.is_file():
            raise t.error(key, f"{t.field(key)} = {t.get(key, str)!r}: {p} does not exist", again)
        files[role] = (p, sha256_of(p))
        return p

    bank = load_bank(named(top, "bank", "bank"))
    camera = load_camera_file(named(top, "camera_file", "camera_file"))
    mount = load_mount_file(named(top, "mount", "mount"))
    refs = top.table("refs")
    references = {name: load_reference(named(refs, name, f"ref:{name}")) for name in refs.keys()}
    refs.done()
    transmitter = top.table("transmitter")
    coil_x_m = transmitter.number("coil_x_mm") / 1000
    gap_m = transmitter.positive("gap_mm", allow_zero=True) / 1000
    transmitter.done()
    top.done()
    return WorldFiles(folder, bank, references, camera, mount, coil_x_m, gap_m, files)
