"""The bank file: one versioned, self-describing ``.npz`` archive that loads without pickle.

Layout (format ``tropha-bank``, version 1): ``meta`` holds UTF-8 JSON (detector, robots, angles,
and per entry its robot, view, source and feature count); ``points`` (sum N, 2) float32 and
``descriptors`` (sum N, D) hold the features of all entries concatenated in entry order.
"""

from __future__ import annotations

import json
import logging
import zipfile
from pathlib import Path

import numpy as np

from tropha_cli.atomic import atomic_write
from tropha_cli.bank.features import DetectorConfig, Features
from tropha_cli.bank.model import Bank, BankEntry, RobotInfo
from tropha_cli.errors import DataError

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


def load_bank(path: Path) -> Bank:
    """Read a bank file, with a clear error for a missing, truncated, foreign or newer file."""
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
        raise DataError(
            f"{path} is not a readable tropha bank (not an .npz archive: truncated, or another kind of file)",
            hint=hint,
        )
    try:
        with np.load(path, allow_pickle=False) as archive:
            if "meta" not in archive.files:
                raise DataError(f"{path} is not a tropha bank (no 'meta' record)", hint=hint)
            meta = json.loads(archive["meta"].tobytes().decode("utf-8"))
            points = archive["points"]
            descriptors = archive["descriptors"]
    except DataError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as err:
        raise DataError(f"{path} is not a readable tropha bank ({err})", hint=hint) from err
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else None
        raise DataError(f"{path} is not a tropha bank (format {found!r})", hint=hint)
    if meta.get("version") != VERSION:
        raise DataError(
            f"{path} is a bank of format version {meta.get('version')}; this tropha reads version {VERSION}",
            hint=hint,
        )
    try:
        entries = []
        offset = 0
        for e in meta["entries"]:
            n = int(e["count"])
            feats = Features(points[offset : offset + n], descriptors[offset : offset + n])
            entries.append(BankEntry(int(e["robot"]), int(e["view"]), feats, e.get("source", "")))
            offset += n
        if offset != len(points) or len(points) != len(descriptors):
            raise ValueError("feature arrays do not match the entry counts")
        robots = [
            RobotInfo(r["name"], r.get("label", ""), r.get("coil_view_deg"), r.get("extra", {}))
            for r in meta["robots"]
        ]
        bank = Bank(
            detector=DetectorConfig.from_dict(meta["detector"]),
            robots=robots,
            angles_deg=[float(a) for a in meta["angles_deg"]],
            entries=entries,
            image_size=(int(meta["image_size"][0]), int(meta["image_size"][1])),
            created=meta.get("created", ""),
        )
    except (KeyError, TypeError, ValueError) as err:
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
