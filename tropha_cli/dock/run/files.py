"""The file side of docking: images, and the dock reference read and written atomically.

Thin readers and writers around the pure parsers in ``reference.py`` and ``mount_file.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tropha_cli.atomic import atomic_write
from tropha_cli.config import read_document
from tropha_cli.dock.procedure.reference import DockReference, parse_reference, reference_to_toml


def read_gray_image(path: Path) -> np.ndarray:
    """Read an image file as (H, W) uint8 grey, or raise DataError naming the file."""
    from tropha_cli.vision.image_file import read_image

    return read_image(path, gray=True)


def load_reference(path: Path) -> DockReference:
    """Read a dock reference (``dock_ref.toml``)."""
    return parse_reference(read_document(path, "dock reference"))


def save_reference(path: Path, ref: DockReference) -> None:
    """Write a dock reference atomically (a crash never leaves half a file)."""
    with atomic_write(Path(path), "w", what="dock reference") as handle:
        handle.write(reference_to_toml(ref))
