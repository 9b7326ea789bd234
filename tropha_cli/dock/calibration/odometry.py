"""Odometry calibration: the base's turn and distance scale factors, measured on the marker.

With the mount known, each camera motion B = c0_T_c1 seen on the marker gives the true base
motion A = X B inv(X) (Eq. 5's conjugation); compared with what the odometry reported it gives

    turn_scale = true turn / odometry turn,   distance_scale = true distance / odometry distance

(least squares over the motions). Full turns (+-360 deg) measure the turn factor best: the
marker comes back into view, at nearly the view it left, so the pose estimate's own bias
cancels and the whole systematic error (10.8 deg for 3 %) is seen. For encoder odometry, d = pi * wheel_diameter * ticks / CPR
per wheel and turn = (d_right - d_left) / wheel_base, so the corrected geometry is

    wheel_diameter' = wheel_diameter * distance_scale
    wheel_base'     = wheel_base * distance_scale / turn_scale

(the wheel distances are all scaled by distance_scale first, then the base that turns them into
the true angle follows). Pure computation; :func:`tropha_cli.dock.calibration.mount.observe_motions`
takes the observations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tropha_cli.dock.calibration.mount import CALIBRATION_HINT, FACE, MotionObservation
from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount, robot_motion
from tropha_cli.geometry.transforms import Pose2D, wrap_angle


@dataclass(frozen=True)
class OdometryCalibration:
    """The measured scale factors (true / odometry) and the corrected wheel geometry."""

    turn_scale: float
    distance_scale: float
    turns: int
    drives: int

    def corrected(self, wheel_base_mm: float, wheel_diameter_mm: float) -> tuple[float, float]:
        """(wheel_base_mm, wheel_diameter_mm) that make the odometry agree with the camera."""
        return (
            wheel_base_mm * self.distance_scale / self.turn_scale,
            wheel_diameter_mm * self.distance_scale,
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "turn_scale": self.turn_scale,
            "distance_scale": self.distance_scale,
            "turns": self.turns,
            "drives": self.drives,
        }


def calibrate_odometry(
    observations: Sequence[MotionObservation], mount: CameraMount
) -> OdometryCalibration:
    """The turn and distance scale factors; DataError without a turn and a drive."""
    x = mount.robot_T_camera()
    turns: list[tuple[float, float]] = []
    drives: list[tuple[float, float]] = []
    for o in observations:
        true = Pose2D.from_transform(robot_motion(o.camera_motion, x))
        if o.is_turn:
            # The camera sees the heading modulo a full turn: unwrap it near the command
            # (so a commanded 360 deg that turned 370 reads 370, not 10).
            commanded = o.commanded if o.commanded else o.odometry.theta_rad
            turns.append((commanded + wrap_angle(true.theta_rad - commanded), commanded))
        else:
            # Signed length along the odometry's direction of travel.
            odo = o.odometry.distance_m
            if odo == 0.0:
                continue
            ux, uy = o.odometry.x_m / odo, o.odometry.y_m / odo
            drives.append((true.x_m * ux + true.y_m * uy, odo))
    if not turns or not drives:
        raise DataError(
            "odometry calibration: needs at least one turn and one drive seen on the marker",
            hint=CALIBRATION_HINT,
        )
    return OdometryCalibration(_ratio(turns), _ratio(drives), len(turns), len(drives))


# A motion whose measured / commanded ratio is this far from the median is a misread marker
# pose (a flipped board), not odometry: dropped.
OUTLIER_FRAC = 0.03


def _ratio(pairs: Sequence[tuple[float, float]]) -> float:
    """Least-squares factor k in measured = k * commanded, over the motions near the median."""
    if not pairs:
        return math.nan
    median = float(np.median([m / c for m, c in pairs]))
    kept = [(m, c) for m, c in pairs if abs(m / c - median) <= OUTLIER_FRAC]
    den = sum(c * c for _, c in kept)
    return sum(m * c for m, c in kept) / den if den else math.nan


FULL_TURN = 2.0 * math.pi
# Full turns both ways (a direction-dependent error averages out), then drives as long as the
# marker stays in view; repeated, since each true move has its own random error.
ODOMETRY_MOTIONS: tuple[tuple[str, float], ...] = (
    ("turn", FULL_TURN),
    FACE[0],
    ("turn", -FULL_TURN),
    FACE[0],
    ("drive", 0.2),
    ("drive", -0.2),
    FACE[0],
) * 6
