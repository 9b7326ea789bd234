"""Read a world folder written by ``tropha sim prepare``: its bank, dock references, camera, mount,
as the ``DockInputs`` every run takes (``DockInputs.from_world``).
"""

from __future__ import annotations

from pathlib import Path

from tropha_cli.bank.store import load_bank
from tropha_cli.config import Table, read_document
from tropha_cli.dock.procedure.receivers import Transmitter
from tropha_cli.dock.run.files import load_reference
from tropha_cli.dock.run.inputs import DockInputs, sha256_of
from tropha_cli.errors import DataError
from tropha_cli.geometry.mount_file import load_mount_file
from tropha_cli.sim.world.prepare import WORLD_FORMAT, WORLD_VERSION
from tropha_cli.vision.camera_file import load_camera_file


def load_world(folder: Path) -> DockInputs:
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
    for key in ("errors", "spread"):  # the robot's errors (world_errors reads them)
        top.get(key, list, [])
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
    bank_path = files["bank"][0]
    return DockInputs(
        bank, str(bank_path), references, Transmitter(camera, mount, coil_x_m, gap_m), files
    )


def world_errors(folder: Path) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The FIELD=VALUE items of how the world's robot differs from its files (fixed, and drawn
    per trial), as ``tropha sim prepare --error/--spread`` wrote them; none in older worlds."""
    top = read_document(Path(folder) / "world.toml", "world file").root()
    found = []
    for key in ("errors", "spread"):
        items = top.get(key, list, [])
        if not all(isinstance(item, str) for item in items):
            raise top.error(key, f"{key} must be a list of FIELD=VALUE strings", "prepare it again")
        found.append(tuple(items))
    return found[0], found[1]
