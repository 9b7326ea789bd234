"""A simulated transmitter base that turns in place and drives straight, with odometry errors.

Pure (no I/O, no clock): the true pose lives here, moves are executed with seeded random
errors, and the odometry reports what was commanded, as a base without feedback would.
The error model (issue 3, section 4: "about 1 % of distance and 1 degree per turn"): each
straight move is off by N(0, 1 %) of its length, each turn by N(0, 1 deg) per 90 deg turned, so
a typical quarter turn of a rotate / go-straight / rotate plan is off by about 1 degree.
Driving straight also drifts the heading (unequal wheels): N(0, 0.5 deg) per metre, applied
half way (the path bends as the heading turns), so a straight move ends off its line and turned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tropha_cli.geometry.motion import MovePlan, rotate, straight
from tropha_cli.geometry.transforms import Pose2D

DISTANCE_ERROR_FRAC = 0.01
TURN_ERROR_FRAC = 1.0 / 90.0  # 1 degree per 90 degrees turned
# Heading drift while driving straight: a real base's wheels differ a little in diameter and
# grip; 0.5 deg per metre is a typical figure for a small differential-drive base.
DRIFT_RAD_PER_M = math.radians(0.5)


@dataclass
class SimBase:
    """A base whose true pose drifts from its odometry by random errors on every move.

    ``turn_error_rad`` adds a fixed-size error of that sigma to every turn, on top of the
    proportional one (0 by default), for stress tests of the alignment loop. ``turn_scale`` and
    ``distance_scale`` make every true turn and drive that factor of the commanded one (1 by
    default): a systematic odometry error (wrong wheel base or wheel diameter) to calibrate away.
    """

    pose: Pose2D = field(default_factory=Pose2D)
    seed: int = 0
    distance_error_frac: float = DISTANCE_ERROR_FRAC
    turn_error_frac: float = TURN_ERROR_FRAC
    turn_error_rad: float = 0.0
    drift_rad_per_m: float = DRIFT_RAD_PER_M
    turn_scale: float = 1.0
    distance_scale: float = 1.0
    bend_rad_per_m: float = 0.0  # systematic heading change per metre driven (unequal wheels)
    odometry: Pose2D = field(default_factory=Pose2D)
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)

    def turn(self, angle_rad: float) -> None:
        """Turn in place by about ``angle_rad``."""
        if angle_rad == 0.0:
            return
        sigma = self.turn_error_frac * abs(angle_rad) + self.turn_error_rad
        self.pose = rotate(
            self.pose, self.turn_scale * angle_rad + float(self._rng.normal(0.0, sigma))
        )
        self.odometry = rotate(self.odometry, angle_rad)

    def drive(self, distance_m: float) -> None:
        """Drive about ``distance_m`` straight ahead (negative = backwards)."""
        if distance_m == 0.0:
            return
        sigma = self.distance_error_frac * abs(distance_m)
        driven = self.distance_scale * distance_m + float(self._rng.normal(0.0, sigma))
        drift = float(self._rng.normal(0.0, self.drift_rad_per_m * abs(distance_m)))
        drift += self.bend_rad_per_m * distance_m
        # The heading turns gradually along the way: half of it before, half after, the
        # midpoint rule for a path of constant curvature.
        pose = rotate(self.pose, drift / 2)
        self.pose = rotate(straight(pose, driven), drift / 2)
        self.odometry = straight(self.odometry, distance_m)

    def execute(self, plan: MovePlan) -> Pose2D:
        """Run a rotate / go-straight / rotate plan; return the pose the odometry believes in."""
        self.turn(plan.rotate1_rad)
        self.drive(plan.straight_m)
        self.turn(plan.rotate2_rad)
        return self.odometry
