"""The image bank in memory: robots, evenly spaced viewpoints, and the features of each view.

State i = (robot r, viewpoint v), flattened row-major: i = r * n_views + v. Viewpoint angle 0 is
the camera looking at the robot's right side; angles grow counter-clockwise seen from above, so
90 is the robot's front (docs/design.md, "Image bank").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tropha_cli.bank.features import DetectorConfig, Features


@dataclass(frozen=True)
class RobotInfo:
    """What the bank knows about one receiver robot type (from ``robots.toml``).

    coil_view_deg: the viewpoint angle from which the coil side is seen, if known.
    extra: further keys of the robot's table, kept for the docking step.
    """

    name: str
    label: str = ""
    coil_view_deg: float | None = None
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class BankEntry:
    """The features of one bank image."""

    robot: int
    view: int
    features: Features
    source: str = ""


@dataclass
class Bank:
    """Robots x viewpoints with the features of each available view."""

    detector: DetectorConfig
    robots: list[RobotInfo]
    angles_deg: list[float]
    entries: list[BankEntry]
    image_size: tuple[int, int] = (0, 0)
    created: str = ""

    @property
    def n_robots(self) -> int:
        return len(self.robots)

    @property
    def n_views(self) -> int:
        return len(self.angles_deg)

    @property
    def view_spacing_deg(self) -> float:
        """Spacing of the (evenly spaced) viewpoints."""
        return 360.0 / self.n_views

    def state_of(self, entry: BankEntry) -> int:
        return entry.robot * self.n_views + entry.view

    def feature_counts(self) -> np.ndarray:
        """(n_robots, n_views) int: features per view, -1 where the view is missing."""
        counts = np.full((self.n_robots, self.n_views), -1, dtype=np.int64)
        for e in self.entries:
            counts[e.robot, e.view] = len(e.features)
        return counts

    def view_extents(self) -> np.ndarray:
        """(n_robots, n_views, 3) float: each view's object centre x, y and half width, pixels.

        From the view's features: their median, and half their 5..95 % horizontal spread (robust
        to a few features on the background). NaN where the view is missing or has no features.
        """
        extents = np.full((self.n_robots, self.n_views, 3), np.nan)
        for e in self.entries:
            points = e.features.points_px
            if len(points):
                low, high = np.percentile(points[:, 0], [5.0, 95.0])
                centre = np.median(points, axis=0)
                extents[e.robot, e.view] = (centre[0], centre[1], max((high - low) / 2.0, 1.0))
        return extents

    def nearest_view(self, angle_deg: float) -> int:
        """Index of the bank viewpoint circularly nearest ``angle_deg``."""
        diffs = [abs((angle_deg - a + 180.0) % 360.0 - 180.0) for a in self.angles_deg]
        return int(np.argmin(diffs))

    def robot_index(self, name: str) -> int | None:
        for i, r in enumerate(self.robots):
            if r.name == name:
                return i
        return None


def check_even_spacing(angles_deg: list[float]) -> None:
    """Raise ValueError unless the angles are evenly spaced around the circle, starting anywhere."""
    n = len(angles_deg)
    if n == 0:
        raise ValueError("no viewpoint angles")
    spacing = 360.0 / n
    start = angles_deg[0]
    for i, a in enumerate(angles_deg):
        expected = (start + i * spacing) % 360.0
        if abs((a - expected + 180.0) % 360.0 - 180.0) > 1e-6:
            raise ValueError(
                f"viewpoints {', '.join(f'{x:g}' for x in angles_deg)} are not evenly spaced "
                f"({spacing:g} degrees apart)"
            )
