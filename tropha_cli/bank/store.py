"""The bank file: one versioned, self-describing ``.npz`` archive that loads without pickle.

Layout (format ``tropha-bank``, version 1): ``meta`` holds UTF-8 JSON (detector, robots, angles,
and per entry its robot, view, source and feature count); ``points`` (sum N, 2) float32 and
``descriptors`` (sum N, D) hold the features of all entries concatenated in entry order.
"""

from __future__ import annotations

import json
import logging
import tempfile
import tokenize
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

from tropha_cli.atomic import atomic_write
from tropha_cli.bank.features import DetectorConfig, Features
from tropha_cli.bank.model import Bank, BankEntry, RobotInfo, check_even_spacing
from tropha_cli.errors import DataError
from tropha_cli.file_kinds import ZIP, file_kind

T = TypeVar("T")
log = logging.getLogger(__name__)

FORMAT = "tropha-bank"
VERSION = 1


def save_bank(bank: Bank, path: Path) -> None:
    """Write ``bank`` to ``path`` atomically (a temporary file renamed on success)."""
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "created": bank.created,
        "detector": bank.detector.to_dict(),
        "angles_deg": list(bank.angles_deg),
        "image_size": list(bank.image_size),
        "robots": [
            {"name": r.name, "label": r.label, "coil_view_deg": r.coil_view_deg, "extra": r.extra}
            for r in bank.robots
        ],
        "entries": [
            {"robot": e.robot, "view": e.view, "source": e.source, "count": len(e.features)}
            for e in bank.entries
        ],
    }
    width = 32 if bank.detector.binary else 128
    dtype = np.uint8 if bank.detector.binary else np.float32
    points = [e.features.points_px for e in bank.entries] or [np.zeros((0, 2), np.float32)]
    descs = [e.features.descriptors for e in bank.entries] or [np.zeros((0, width), dtype)]
    with atomic_write(Path(path), what="bank file") as handle:
        np.savez(
            handle,
            meta=np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8),
            points=np.concatenate(points).astype(np.float32),
            descriptors=np.concatenate(descs).astype(dtype),
        )
    log.info("wrote %s: %d images", path, len(bank.entries))


def check_writable(path: Path, *, what: str = "bank file", option: str = "-o") -> None:
    """Raise DataError now unless a file can be written at ``path``, before any long work.

    It makes and removes a temporary file in the target folder (the way the final write will go),
    so a read-only file system, a missing permission or a file in place of a folder is found
    before the features are extracted, not after.
    """
    path = Path(path)
    hint = f"give {option} a file path in a writable folder"
    if path.is_dir():
        raise DataError(f"{option} {path} is a folder", hint=f"give {option} the {what} to write")
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = (
            folder.parent
        )  # atomic_write makes the missing folders; the first one must allow it
    try:
        if not folder.is_dir():
            raise NotADirectoryError(20, f"{folder} is not a folder")
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as err:
        raise DataError(f"cannot write {what} {path}: {err.strerror or err}", hint=hint) from err


def load_bank(path: Path) -> Bank:
    """Read a bank file, with a clear error for a missing, truncated, foreign, damaged or newer file."""
    path = Path(path)
    hint = f"rebuild it with 'tropha bank build SRC -o {path}'"
    if not path.is_file():
        if path.is_dir():
            raise DataError(
                f"{path} is a folder, not a bank file",
                hint="give the file written by 'tropha bank build SRC -o FILE'",
            )
        raise DataError(
            f"bank file {path} does not exist", hint="build one with 'tropha bank build'"
        )
    # np.load of a file that is no zip archive tries pickle and suggests allow_pickle=True:
    # not advice to pass on for a file that is no bank at all.
    if not zipfile.is_zipfile(path):
        kind = file_kind(path)
        # another kind of file (a zip that is not one is a bank cut short): building over it
        # would destroy it
        if kind is not None and kind != ZIP:
            raise DataError(
                f"{path} is not a tropha bank: it is {kind}",
                hint="give the .bank file that 'tropha bank build SRC -o FILE' wrote",
            )
        raise DataError(
            f"{path} is not a readable tropha bank (not an .npz archive: truncated, or another kind of file)",
            hint=hint,
        )
    meta, points, descriptors = _read_records(path, hint)
    if meta.get("format") != FORMAT:
        raise DataError(f"{path} is not a tropha bank (format {meta.get('format')!r})", hint=hint)
    if meta.get("version") != VERSION:
        raise DataError(
            f"{path} is a bank of format version {meta.get('version')}; this tropha reads version {VERSION}",
            hint=hint,
        )
    try:
        bank = _bank_from_records(meta, points, descriptors)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as err:
        raise DataError(f"{path} is a damaged tropha bank ({err})", hint=hint) from err
    log.info(
        "loaded %s: %d robots x %d viewpoints, %d images, %d %s features",
        path,
        bank.n_robots,
        bank.n_views,
        len(bank.entries),
        len(points),
        bank.detector.name,
    )
    return bank


def refuse_to_overwrite_foreign(path: Path, option: str = "-o") -> None:
    """DataError if ``path`` is a file that is not a tropha bank (an image, a log, a camera
    file): ``bank build -o`` replaced a camera file with a bank without a word."""
    path = Path(path)
    if path.is_file() and path.stat().st_size and not zipfile.is_zipfile(path):
        kind = file_kind(path) or "a file of another kind"
        raise DataError(
            f"{option} {path} exists and is {kind}, not a tropha bank: refusing to overwrite it",
            hint=f"give {option} a new path (e.g. robots.bank), or remove that file first",
        )


def _read_records(path: Path, hint: str) -> tuple[dict, np.ndarray, np.ndarray]:
    """The JSON record and the two feature arrays of the archive at ``path``, or a DataError."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            if "meta" not in archive.files:
                raise DataError(f"{path} is not a tropha bank (no 'meta' record)", hint=hint)
            records = {name: archive[name] for name in ("meta", "points", "descriptors")}
    except DataError:
        raise
    # A damaged .npy member fails in numpy's header parser with whatever its tokenizer raises
    # (SyntaxError, tokenize.TokenError), not only ValueError.
    except (
        zipfile.BadZipFile,
        EOFError,
        OSError,
        ValueError,
        KeyError,
        SyntaxError,
        tokenize.TokenError,
    ) as err:
        raise DataError(f"{path} is not a readable tropha bank ({err})", hint=hint) from err
    for name, array in records.items():
        # A member stored without the .npy suffix comes back as raw bytes, not an array.
        if not isinstance(array, np.ndarray):
            raise DataError(
                f"{path} is a damaged tropha bank ({name!r} is not an array record)", hint=hint
            )
    raw = records["meta"]
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise DataError(
            f"{path} is a damaged tropha bank ('meta' is a {raw.dtype} array of shape "
            f"{raw.shape}, not UTF-8 JSON bytes)",
            hint=hint,
        )
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (ValueError, RecursionError) as err:  # UnicodeDecodeError, JSONDecodeError
        raise DataError(
            f"{path} is a damaged tropha bank ('meta' is not JSON: {err})", hint=hint
        ) from err
    if not isinstance(meta, dict):
        raise DataError(
            f"{path} is not a tropha bank ('meta' holds a {type(meta).__name__}, not a record)",
            hint=hint,
        )
    return meta, records["points"], records["descriptors"]


def _field(name: str, read: Callable[[], T]) -> T:
    """``read()`` of the meta record's field ``name``; a ValueError naming the field if it fails."""
    try:
        return read()
    except KeyError as err:
        missing = err.args[0] if err.args else name
        if missing == name:
            raise ValueError(f"meta field {name!r} is missing") from err
        raise ValueError(f"meta field {name!r}: no {missing!r}") from err
    except (TypeError, ValueError, AttributeError, IndexError) as err:
        raise ValueError(f"meta field {name!r}: {err}") from err


def _detector(meta: dict) -> DetectorConfig:
    if not isinstance(meta["detector"], dict):
        raise TypeError("the detector settings are not a record")
    return DetectorConfig.from_dict(meta["detector"])


def _bank_from_records(meta: dict, points: np.ndarray, descriptors: np.ndarray) -> Bank:
    """The bank the records describe; ValueError (or KeyError, TypeError) where they disagree."""
    detector = _field("detector", lambda: _detector(meta))
    angles = _field("angles_deg", lambda: [float(a) for a in meta["angles_deg"]])
    check_even_spacing(angles)
    robots = _field(
        "robots",
        lambda: [
            RobotInfo(r["name"], r.get("label", ""), r.get("coil_view_deg"), r.get("extra", {}))
            for r in meta["robots"]
        ],
    )
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"keypoints of shape {points.shape}, not (N, 2)")
    width = 32 if detector.binary else 128
    if descriptors.ndim != 2 or descriptors.shape[1] != width:
        raise ValueError(f"descriptors of shape {descriptors.shape}, not (N, {width})")
    entries = _field(
        "entries", lambda: _entries(meta["entries"], points, descriptors, robots, angles)
    )
    return Bank(
        detector=detector,
        robots=robots,
        angles_deg=angles,
        entries=entries,
        image_size=_field(
            "image_size", lambda: (int(meta["image_size"][0]), int(meta["image_size"][1]))
        ),
        created=str(meta.get("created", "")),
    )


def _entries(
    records: list, points: np.ndarray, descriptors: np.ndarray, robots: list, angles: list
) -> list[BankEntry]:
    """The bank images the ``entries`` records describe, each with its slice of the features."""
    entries = []
    offset = 0
    for e in records:
        n, robot, view = int(e["count"]), int(e["robot"]), int(e["view"])
        if n < 0 or not 0 <= robot < len(robots) or not 0 <= view < len(angles):
            raise ValueError(f"entry {e!r} is outside the bank's robots and viewpoints")
        feats = Features(points[offset : offset + n], descriptors[offset : offset + n])
        entries.append(BankEntry(robot, view, feats, str(e.get("source", ""))))
        offset += n
    if offset != len(points) or len(points) != len(descriptors):
        raise ValueError("feature arrays do not match the entry counts")
    return entries
