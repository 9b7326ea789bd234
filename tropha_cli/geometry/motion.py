"""Rotate / go-straight / rotate plans for a base that turns in place and drives straight.

The transmitter moves like a vacuum-cleaning robot (paper section 4, Fig. 10): turn to face
the target point, drive the distance, turn to the final heading. Dead reckoning composes the
executed moves into the pose they reach. Poses are (x_m, y_m, theta_rad) on the floor; angles
are counter-clockwise seen from above (REP 103).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tropha_cli.geometry.transforms import Pose2D, wrap_angle

# Below this distance the target counts as reached: turning to face a point a few microns away
# would be a random, large and useless rotation.
MIN_STRAIGHT_M = 1e-4


@dataclass(frozen=True)
class MovePlan:
    """Turn by ``rotate1_rad``, drive ``straight_m`` (negative = backwards), turn by ``rotate2_rad``."""

    rotate1_rad: float
    straight_m: float
    rotate2_rad: float

    @property
    def total_turn_rad(self) -> float:
        """The sum of both turn magnitudes (what the plan costs in turning)."""
        return abs(self.rotate1_rad) + abs(self.rotate2_rad)

    def text(self, columns: bool = False) -> str:
        """For people: 'turn +5.0 deg, drive -45.9 mm, turn -5.0 deg' (``columns``: padded to
        line up, as a trace prints it)."""
        turn, drive = (6, 7) if columns else (0, 0)
        return (
            f"turn {math.degrees(self.rotate1_rad):+{turn}.1f} deg, "
            f"drive {self.straight_m * 1000:+{drive}.1f} mm, "
            f"turn {math.degrees(self.rotate2_rad):+{turn}.1f} deg"
        )


def plan_move(target: Pose2D, allow_reverse: bool = False) -> MovePlan:
    """The plan that takes a base from its origin to ``target`` (given in the base's own frame).

    With ``allow_reverse`` the base may drive backwards: of the forward and the backward plan
    the one with less total turning is chosen (turns cost odometry accuracy).
    """
    distance_m = math.hypot(target.x_m, target.y_m)
    if distance_m < MIN_STRAIGHT_M:
        return MovePlan(0.0, 0.0, wrap_angle(target.theta_rad))
    bearing_rad = math.atan2(target.y_m, target.x_m)
    forward = MovePlan(bearing_rad, distance_m, wrap_angle(target.theta_rad - bearing_rad))
    if not allow_reverse:
        return forward
    back_bearing = wrap_angle(bearing_rad + math.pi)
    backward = MovePlan(back_bearing, -distance_m, wrap_angle(target.theta_rad - back_bearing))
    return backward if backward.total_turn_rad < forward.total_turn_rad else forward


def rotate(pose: Pose2D, angle_rad: float) -> Pose2D:
    """The pose after turning in place by ``angle_rad``."""
    return Pose2D(pose.x_m, pose.y_m, wrap_angle(pose.theta_rad + angle_rad))


def straight(pose: Pose2D, distance_m: float) -> Pose2D:
    """The pose after driving ``distance_m`` along the current heading (negative = backwards)."""
    return Pose2D(
        pose.x_m + distance_m * math.cos(pose.theta_rad),
        pose.y_m + distance_m * math.sin(pose.theta_rad),
        pose.theta_rad,
    )


def dead_reckon(pose: Pose2D, plan: MovePlan) -> Pose2D:
    """The pose reached from ``pose`` by executing ``plan`` exactly (dead reckoning)."""
    return rotate(straight(rotate(pose, plan.rotate1_rad), plan.straight_m), plan.rotate2_rad)
