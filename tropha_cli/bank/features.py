"""Local features of one image: the detector configuration, extraction and image normalisation."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

DETECTORS = ("sift", "orb")


@dataclass(frozen=True)
class DetectorConfig:
    """How features are extracted; stored in the bank so that queries use the same settings.

    SURF (the paper's detector, Hessian threshold 400) is patented and absent from pip OpenCV:
    SIFT is the default, ORB the fast binary option.
    """

    name: str = "sift"
    max_features: int = 0  # 0 = no limit (SIFT); ORB needs a limit and uses 500 when 0
    # Lower than OpenCV's 0.04: bank images are often small (128 px) and a lower threshold keeps
    # enough keypoints per view to separate neighbouring viewpoints (measured on COIL-100).
    contrast_threshold: float = 0.005
    # RootSIFT (Arandjelovic & Zisserman 2012): L1-normalise then square-root, so that L2 distance
    # compares like the Hellinger kernel; it raises match precision at no cost.
    rootsift: bool = True

    def __post_init__(self) -> None:
        if self.name not in DETECTORS:
            raise ValueError(
                f"unknown detector {self.name!r}; choose one of {', '.join(DETECTORS)}"
            )

    @property
    def binary(self) -> bool:
        """True when descriptors are bit strings compared by Hamming distance."""
        return self.name == "orb"

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> DetectorConfig:
        return cls(**{k: data[k] for k in cls.__dataclass_fields__ if k in data})


@dataclass(frozen=True)
class Features:
    """Keypoints and descriptors of one image.

    points_px: (N, 2) float32, pixels. descriptors: (N, D) float32 (SIFT) or uint8 (ORB).
    """

    points_px: np.ndarray
    descriptors: np.ndarray

    def __len__(self) -> int:
        return int(self.points_px.shape[0])


def to_gray8(image: np.ndarray) -> np.ndarray:
    """Any image (gray, gray + alpha, BGR, BGRA; 8, 12 or 16 bit or float in 0..1) as (H, W) uint8."""
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (1, 2):  # gray, or gray + alpha
        img = img[:, :, 0]
    if img.ndim == 3 and img.shape[2] in (3, 4):
        code = cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        img = cv2.cvtColor(img, code)
    if img.ndim != 2:
        raise ValueError(f"expected a (H, W) image or (H, W, 1..4), got shape {img.shape}")
    if img.dtype == np.uint8:
        return img
    if img.dtype == np.uint16:
        # Keep the 8 highest bits in use: a 12-bit camera image stored as 16 bit (values up to
        # 4095) would otherwise come out nearly black, with few features.
        shift = max(0, int(img.max(initial=0)).bit_length() - 8)
        return (img >> shift).astype(np.uint8)
    if np.issubdtype(img.dtype, np.floating):
        return np.clip(img * 255.0, 0, 255).astype(np.uint8)
    return cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


class FeatureExtractor:
    """Extracts :class:`Features` with one configured OpenCV detector (reused across images)."""

    def __init__(self, config: DetectorConfig) -> None:
        self.config = config
        if config.name == "sift":
            self._detector = cv2.SIFT_create(
                nfeatures=config.max_features, contrastThreshold=config.contrast_threshold
            )
        else:
            self._detector = cv2.ORB_create(nfeatures=config.max_features or 500)

    def extract(self, image: np.ndarray) -> Features:
        """Features of ``image`` (any depth or channel count)."""
        gray = to_gray8(image)
        keypoints, descriptors = self._detector.detectAndCompute(gray, None)
        width = 32 if self.config.binary else 128
        if descriptors is None or not keypoints:
            dtype = np.uint8 if self.config.binary else np.float32
            return Features(np.zeros((0, 2), np.float32), np.zeros((0, width), dtype))
        points = np.array([kp.pt for kp in keypoints], dtype=np.float32).reshape(-1, 2)
        if self.config.name == "sift" and self.config.rootsift:
            descriptors = np.sqrt(descriptors / (descriptors.sum(axis=1, keepdims=True) + 1e-7))
        if not self.config.binary:
            descriptors = descriptors.astype(np.float32)
        return Features(points, np.ascontiguousarray(descriptors))
