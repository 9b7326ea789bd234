"""The pinhole camera model with OpenCV lens distortion, shared by renderer, calibration and pose."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics of one camera in OpenCV conventions (x right, y down, z forward).

    camera_matrix: (3, 3) float64, pixels. dist_coeffs: (N,) float64, OpenCV order
    (k1, k2, p1, p2[, k3[, k4, k5, k6]]). image_size: (width, height) pixels.
    """

    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    image_size: tuple[int, int]
    name: str = ""
    # Optional calibration quality, carried through files for diagnostics.
    rms_px: float | None = None
    extras: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        k = np.asarray(self.camera_matrix, dtype=np.float64)
        d = np.asarray(self.dist_coeffs, dtype=np.float64).reshape(-1)
        if k.shape != (3, 3):
            raise ValueError(f"camera_matrix must be 3x3, got shape {k.shape}")
        if d.size not in (0, 4, 5, 8, 12, 14):
            raise ValueError(f"dist_coeffs must have 0, 4, 5, 8, 12 or 14 values, got {d.size}")
        object.__setattr__(self, "camera_matrix", k)
        object.__setattr__(self, "dist_coeffs", d)
        object.__setattr__(self, "image_size", (int(self.image_size[0]), int(self.image_size[1])))

    @classmethod
    def from_fov(cls, width: int, height: int, focal_px: float, dist_coeffs=()) -> CameraModel:
        """A camera with square pixels and the principal point at the image centre."""
        k = np.array([[focal_px, 0, (width - 1) / 2], [0, focal_px, (height - 1) / 2], [0, 0, 1]])
        return cls(k, np.asarray(dist_coeffs, dtype=np.float64), (width, height))

    @property
    def fx(self) -> float:
        return float(self.camera_matrix[0, 0])

    @property
    def fy(self) -> float:
        return float(self.camera_matrix[1, 1])

    @property
    def cx(self) -> float:
        return float(self.camera_matrix[0, 2])

    @property
    def cy(self) -> float:
        return float(self.camera_matrix[1, 2])
