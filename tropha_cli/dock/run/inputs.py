"""A docking run's inputs in one shape, whichever way the run comes: a simulated world's folder,
a transmitter profile, or a log's attachments (each may be overridden on the command line).

``DockInputs`` holds the bank, the dock references and the transmitter (camera, mount, coil),
with the path and SHA-256 of every file they came from. From it a run takes its procedure
context (``context``), its bank matcher (``matcher``, built once per bank in a process) and its
perception (``perception``). I/O at the edge: the files are read and checked here.
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tropha_cli.bank.model import Bank
from tropha_cli.dock.procedure.machine import Context, ProcedureConfig
from tropha_cli.dock.procedure.receivers import Transmitter, receiver_types
from tropha_cli.dock.procedure.reference import DockReference
from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount

if TYPE_CHECKING:
    from tropha_cli.bank.scoring import BankMatcher
    from tropha_cli.dock.run.dock_log import DockLog
    from tropha_cli.dock.run.profile import TransmitterProfile
    from tropha_cli.dock.run.runner import Perception

Files = dict[str, tuple[Path, str]]  # role ("bank", "ref:R1", ...) -> (path, SHA-256)

# A fleet's logs mostly share one bank: replays of many logs in one process load it and build
# its FLANN index once (the index is seeded, so a reused one scores exactly as a new one would).
_BANKS: dict[str, Bank] = {}  # SHA-256 of a bank file -> the loaded bank
_MATCHERS: dict[int, tuple[Bank, BankMatcher]] = {}  # id(bank) -> (the bank, its matcher)
_CACHED = 4


def sha256_of(path: Path) -> str:
    """The SHA-256 of a file's bytes (what a log records of each input)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@dataclass(frozen=True)
class DockInputs:
    """What a docking run is given, loaded and checked."""

    bank: Bank
    bank_name: str  # for messages: the bank's path, or the log it is attached to
    references: Mapping[str, DockReference]
    transmitter: Transmitter
    files: Files  # the files they came from (a log's inputs are its attachments: none)
    changed: tuple[str, ...] = ()  # inputs that differ from what a logged run used

    @classmethod
    def from_world(cls, folder: Path) -> DockInputs:
        """The inputs of a world folder written by ``tropha sim prepare``."""
        from tropha_cli.dock.run.world_file import load_world

        return load_world(folder)

    @classmethod
    def from_profile(cls, profile: TransmitterProfile) -> DockInputs:
        """The inputs a transmitter profile names; DataError naming a missing file."""
        from tropha_cli.bank.store import load_bank
        from tropha_cli.dock.run.files import load_reference
        from tropha_cli.geometry.mount_file import load_mount_file
        from tropha_cli.vision.camera_file import load_camera_file

        for role, path in profile.input_files().items():
            if not path.is_file():
                raise DataError(
                    f"{profile.source}: the {role} file {path} does not exist",
                    hint="for rigs/transmitter-sim.toml run 'tropha sim prepare out/demo/world' "
                    "(or 'make demo') first; else fix the path in the profile",
                )
        transmitter = Transmitter(
            load_camera_file(profile.camera.camera_file),
            load_mount_file(profile.camera.mount_file),
            profile.dock.coil_x_m,
            profile.dock.gap_m,
        )
        return cls(
            load_bank(profile.dock.bank),
            str(profile.dock.bank),
            {name: load_reference(path) for name, path in profile.dock.refs.items()},
            transmitter,
            {role: (path, sha256_of(path)) for role, path in profile.input_files().items()},
        )

    @classmethod
    def from_log(
        cls,
        log: DockLog,
        bank_path: Path | None = None,
        ref_paths: Mapping[str, Path] | None = None,
    ) -> DockInputs:
        """The inputs of a logged run, from its attachments, or from the files given instead
        (``changed`` names those that differ from what the run used)."""
        changed: list[str] = []
        if bank_path is not None:
            bank = _bank_file(bank_path)
            bank_name = str(bank_path)
            if sha256_of(bank_path) != log.input_hashes.get("bank", "").split(" ")[0]:
                changed.append(f"bank {bank_path}")
        else:
            name, data = _attached(log, "bank")
            bank = _bank_bytes(name, data)
            bank_name = f"{log.path} (attached {name})"
        refs = _attached_references(log)
        for robot, path in (ref_paths or {}).items():
            from tropha_cli.dock.run.files import load_reference

            refs[robot] = load_reference(path)
            changed.append(f"dock reference of {robot} {path}")
        tx = log.settings.get("transmitter", {})
        transmitter = Transmitter(
            _attached_camera(log), _attached_mount(log), float(tx["coil_x_m"]), float(tx["gap_m"])
        )
        return cls(bank, bank_name, refs, transmitter, {}, tuple(changed))

    def with_mount(self, mount: CameraMount) -> DockInputs:
        """These inputs with the camera mounted as ``mount`` (a calibrated or perturbed one)."""
        return replace(self, transmitter=replace(self.transmitter, mount=mount))

    def context(self, config: ProcedureConfig) -> Context:
        """The procedure's context; DataError when the bank lacks what docking needs."""
        if self.bank.n_views < 2:
            raise DataError(
                f"bank {self.bank_name} has {self.bank.n_views} viewpoint(s); docking needs a ring"
            )
        receivers = receiver_types(self.bank, self.references, self.bank_name)
        return Context(tuple(receivers), tuple(self.bank.angles_deg), self.transmitter, config)

    def matcher(self) -> BankMatcher:
        """The bank's matcher, built once per bank in this process."""
        from tropha_cli.bank.scoring import BankMatcher

        key = id(self.bank)
        if key not in _MATCHERS:
            if len(_MATCHERS) >= _CACHED:
                _MATCHERS.pop(next(iter(_MATCHERS)))
            _MATCHERS[key] = (self.bank, BankMatcher(self.bank))
        return _MATCHERS[key][1]

    def perception(self, config: ProcedureConfig) -> Perception:
        """The perception a run with these settings uses."""
        from tropha_cli.dock.run.runner import Perception

        return Perception.of(self.matcher(), config)


def _remember(sha: str, bank: Bank) -> Bank:
    if len(_BANKS) >= _CACHED:
        _BANKS.pop(next(iter(_BANKS)))
    _BANKS[sha] = bank
    return bank


def _bank_file(path: Path) -> Bank:
    from tropha_cli.bank.store import load_bank

    if not Path(path).is_file():
        load_bank(path)  # its DataError names the file and the fix
    sha = sha256_of(path)
    return _BANKS.get(sha) or _remember(sha, load_bank(path))


def _bank_bytes(name: str, data: bytes) -> Bank:
    import tempfile

    from tropha_cli.bank.store import load_bank

    sha = hashlib.sha256(data).hexdigest()
    if sha in _BANKS:
        return _BANKS[sha]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / (name or "bank.bank")
        path.write_bytes(data)
        return _remember(sha, load_bank(path))


def _attached(log: DockLog, role: str) -> tuple[str, bytes]:
    if role not in log.inputs:
        recorded = log.input_hashes.get(role, "")
        what = (
            f" (the run used {recorded.split(' ', 1)[-1]}, SHA-256 {recorded.split(' ')[0]})"
            if recorded
            else ""
        )
        raise DataError(
            f"{log.path} does not hold the run's {role}{what}: the run ended before it was "
            "attached, or the log is cut short",
            hint=f"give it on the command line (--{role.split(':')[0].replace('_', '-')} FILE)",
        )
    return log.inputs[role]


def _toml(data: bytes) -> dict[str, Any]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    return tomllib.loads(data.decode("utf-8"))


def _attached_references(log: DockLog) -> dict[str, DockReference]:
    from tropha_cli.dock.procedure.reference import parse_reference

    return {
        role[4:]: parse_reference(_toml(data), f"{log.path}:{name}")
        for role, (name, data) in log.inputs.items()
        if role.startswith("ref:")
    }


def _attached_camera(log: DockLog) -> Any:
    from tropha_cli.vision.camera_file import parse_camera_text

    _, text = _attached(log, "camera_file")
    return parse_camera_text(text.decode("utf-8"), f"{log.path}:camera_file")


def _attached_mount(log: DockLog) -> CameraMount:
    from tropha_cli.geometry.mount_file import parse_mount

    _, text = _attached(log, "mount")
    return parse_mount(_toml(text), f"{log.path}:mount")
