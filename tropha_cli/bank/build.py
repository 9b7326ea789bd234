"""Building a bank from images: features per view, checked for the problems a user can fix."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from tropha_cli.bank.features import DetectorConfig, FeatureExtractor
from tropha_cli.bank.model import Bank, BankEntry, RobotInfo, check_even_spacing
from tropha_cli.errors import DataError, InputError

log = logging.getLogger(__name__)

MIN_FEATURES = 5  # a homography needs 4 correspondences; RANSAC needs one more to reject anything


@dataclass(frozen=True)
class ViewImage:
    """One bank image: its robot, its viewpoint angle and its pixels (None when unreadable)."""

    robot: str
    angle_deg: float
    image: np.ndarray | None
    source: str


def build_bank(
    views: Iterable[ViewImage],
    robots: list[RobotInfo],
    angles_deg: list[float],
    detector: DetectorConfig,
    *,
    min_features: int = MIN_FEATURES,
    created: str = "",
    progress: Callable[[ViewImage], None] | None = None,
) -> Bank:
    """Extract the features of every view and assemble the bank.

    Unreadable images are skipped with a warning; an image with fewer than ``min_features``
    features is an error naming it, since a view that cannot be matched silently weakens the bank.
    """
    try:
        check_even_spacing(angles_deg)
    except ValueError as err:
        raise InputError(
            f"bank viewpoints: {err}", hint="bank viewpoints must be evenly spaced, e.g. 0:360:45"
        ) from err
    extractor = FeatureExtractor(detector)
    view_of = {round(a % 360.0, 6): i for i, a in enumerate(angles_deg)}
    robot_of = {r.name: i for i, r in enumerate(robots)}
    entries: list[BankEntry] = []
    size: tuple[int, int] = (0, 0)
    for view in views:
        if progress:
            progress(view)
        if view.image is None:
            log.warning("skipping %s: not a readable image", view.source)
            continue
        feats = extractor.extract(view.image)
        log.debug("%s: %d features", view.source, len(feats))
        if len(feats) < min_features:
            raise DataError(
                f"{view.source} has only {len(feats)} features (at least {min_features} are needed)",
                hint="use a sharper, more textured view, lower --min-features, or remove the image",
            )
        size = (int(view.image.shape[1]), int(view.image.shape[0]))
        entries.append(
            BankEntry(
                robot_of[view.robot], view_of[round(view.angle_deg % 360.0, 6)], feats, view.source
            )
        )
    if not entries:
        raise DataError("no readable bank image", hint="check the image files")
    present = {(e.robot, e.view) for e in entries}
    for r, robot in enumerate(robots):
        missing = [f"{angles_deg[v]:g}" for v in range(len(angles_deg)) if (r, v) not in present]
        if missing:
            log.warning("robot %s has no bank image at %s degrees", robot.name, ", ".join(missing))
    return Bank(detector, robots, [float(a) for a in angles_deg], entries, size, created)
