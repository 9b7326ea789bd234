"""The file side of docking: images, and the dock reference read and written atomically.

Thin readers and writers around the pure parsers in ``reference.py`` and ``mount_file.py``.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from tropha_cli.atomic import atomic_write
from tropha_cli.config import read_document
from tropha_cli.dock.reference import DockReference, parse_reference, reference_to_toml
from tropha_cli.errors import DataError


def read_gray_image(path: Path) -> np.ndarray:
    """Read an image file as (H, W) uint8 grey, or raise DataError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"image {path} does not exist", hint="check the path")
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise DataError(
            f"image {path} cannot be decoded",
            hint="give a PNG, JPEG, BMP or TIFF file that OpenCV can read",
        )
    return image


def load_reference(path: Path) -> DockReference:
    """Read a dock reference (``dock_ref.toml``)."""
    return parse_reference(read_document(path, "dock reference"))


def save_reference(path: Path, ref: DockReference) -> None:
    """Write a dock reference atomically (a crash never leaves half a file)."""
    with atomic_write(Path(path), "w", what="dock reference") as handle:
        handle.write(reference_to_toml(ref))
