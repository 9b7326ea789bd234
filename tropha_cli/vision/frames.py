"""The camera as the docking procedure sees it: the latest frame, with its time stamp.

A narrow protocol: the simulated world's rendered camera and a ``cv2.VideoCapture`` source
implement it, so the procedure's runner takes pictures without knowing from where.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Frame:
    """One camera image. image: (h, w, 3) uint8 BGR or (h, w) uint8 grey; t_ns: capture time."""

    image: np.ndarray
    t_ns: int


class CameraSource(Protocol):
    """A camera that gives its newest frame (stale buffered frames dropped)."""

    def read(self) -> Frame:
        """The newest frame; raises ``tropha_cli.errors.CameraError`` when none comes in time."""
        ...
