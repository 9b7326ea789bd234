"""The one image-file reader of the project (bank sources, calibration views, marker images).

``read_image`` raises a DataError naming the file; ``try_read_image`` returns None instead, for
callers that skip an unreadable file with a warning (bank sources, evaluation queries). OpenCV is
imported on use: finding files must not need it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tropha_cli.errors import DataError

FORMATS_HINT = "give a PNG, JPEG, BMP or TIFF file that OpenCV can read"


def try_read_image(path: Path, *, gray: bool = False) -> np.ndarray | None:
    """The image at ``path`` (any depth; ``gray``: 8-bit grey as OpenCV decodes it), or None.

    None for a missing or undecodable file and for a multi-band image (more than 4 channels is
    no camera image).
    """
    import cv2

    if not Path(path).is_file():
        return None  # without asking OpenCV, which prints a warning of its own
    try:
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_UNCHANGED)
    except cv2.error:
        return None
    if image is None or image.ndim == 2 or (image.ndim == 3 and 1 <= image.shape[2] <= 4):
        return image
    return None


def read_image(path: Path, *, gray: bool = False, hint: str | None = None) -> np.ndarray:
    """The image at ``path`` (see ``try_read_image``); DataError naming the file otherwise."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"image {path} does not exist", hint=hint or "check the path")
    image = try_read_image(path, gray=gray)
    if image is None:
        raise DataError(
            f"image {path} cannot be read: OpenCV does not decode it", hint=FORMATS_HINT
        )
    return image
