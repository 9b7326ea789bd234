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
from tropha_cli.dock.files import load_reference
from tropha_cli.dock.mount_file import load_mount_file, read_toml
from tropha_cli.dock.reference import DockReference
from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount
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
    doc = read_toml(path, "world file")
    if doc.get("format") != WORLD_FORMAT:
        raise DataError(f"{path} is not a tropha world file (format {doc.get('format')!r})")
    if doc.get("version") != WORLD_VERSION:
        raise DataError(
            f"{path} is world version {doc.get('version')!r}; this tropha reads version "
            f"{WORLD_VERSION} (written by tropha {doc.get('tropha_version', '?')})",
            hint=f"prepare it again with 'tropha sim prepare {folder}'",
        )
    files: dict[str, tuple[Path, str]] = {}

    def named(key: str) -> Path:
        value = doc.get(key)
        if not isinstance(value, str):
            raise DataError(f"{path}: {key} must name a file", hint="prepare the world again")
        p = folder / value
        if not p.is_file():
            raise DataError(
                f"{path}: {key} = {value!r} does not exist", hint="prepare the world again"
            )
        files[key] = (p, sha256_of(p))
        return p

    bank = load_bank(named("bank"))
    camera = load_camera_file(named("camera_file"))
    mount = load_mount_file(named("mount"))
    refs_table = doc.get("refs", {})
    transmitter = doc.get("transmitter", {})
    if not isinstance(refs_table, dict) or not isinstance(transmitter, dict):
        raise DataError(
            f"{path}: [refs] and [transmitter] must be tables", hint="prepare the world again"
        )
    references = {}
    for name, rel in refs_table.items():
        p = folder / str(rel)
        if not p.is_file():
            raise DataError(
                f"{path}: refs.{name} = {rel!r} does not exist", hint="prepare the world again"
            )
        references[name] = load_reference(p)
        files[f"ref:{name}"] = (p, sha256_of(p))
    try:
        coil_x_m = float(transmitter["coil_x_mm"]) / 1000
        gap_m = float(transmitter["gap_mm"]) / 1000
    except (KeyError, TypeError, ValueError) as err:
        raise DataError(
            f"{path}: [transmitter] needs coil_x_mm and gap_mm ({err})",
            hint="prepare the world again",
        ) from None
    return WorldFiles(folder, bank, references, camera, mount, coil_x_m, gap_m, files)
