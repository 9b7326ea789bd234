"""Moving around a receiver: orbit steps, the receiver's pose from one view, poses beside it.

Pure planar geometry for the docking procedure (docs/design.md, "The procedure"). Poses are
``Pose2D`` (x_m, y_m, theta_rad) on the floor, angles counter-clockwise seen from above
(REP 103). A viewpoint angle is where the camera stands around the receiver: 0 on its right
side (-y), 90 in front (+x), growing counter-clockwise, as in the image bank.
"""

from __future__ import annotations

import math

from tropha_cli.geometry.motion import MovePlan, plan_move
from tropha_cli.geometry.transforms import Pose2D, wrap_angle


def orbit_target(centre_robot: tuple[float, float], step_rad: float) -> Pose2D:
    """The pose ``step_rad`` around the receiver centre (counter-clockwise > 0), facing it.

    centre_robot: the receiver centre in the current robot frame. The robot keeps its range:
    it moves along the circle through its position, so the chord is 2 R sin(|s| / 2) and the
    heading changes by the bearing error plus ``step_rad`` (docs/design.md, "Orbit").
    """
    cx, cy = centre_robot
    c, s = math.cos(step_rad), math.sin(step_rad)
    # The robot is at -c seen from the centre; rotating that by the step about the centre:
    x = cx - (c * cx - s * cy)
    y = cy - (s * cx + c * cy)
    return Pose2D(x, y, math.atan2(cy - y, cx - x))


def orbit_plan(centre_robot: tuple[float, float], step_rad: float) -> MovePlan:
    """The rotate / go-straight / rotate move of one orbit step (see ``orbit_target``)."""
    return plan_move(orbit_target(centre_robot, step_rad))


def view_angle_of(receiver: Pose2D, camera_xy: tuple[float, float]) -> float:
    """The viewpoint angle (rad, 0..2 pi) from which a camera at ``camera_xy`` sees ``receiver``."""
    dx, dy = camera_xy[0] - receiver.x_m, camera_xy[1] - receiver.y_m
    direction = math.atan2(dy, dx) - receiver.theta_rad  # in the receiver's frame
    # The camera of viewpoint a stands at (sin a, -cos a): direction = a - 90 deg.
    return (direction + math.pi / 2) % (2 * math.pi)


def receiver_from_view(
    centre_xy: tuple[float, float], camera_xy: tuple[float, float], view_rad: float
) -> Pose2D:
    """The receiver's pose from its centre and the viewpoint a camera at ``camera_xy`` sees.

    Inverse of ``view_angle_of``: the receiver's heading is the direction to the camera less
    (viewpoint - 90 deg).
    """
    direction = math.atan2(camera_xy[1] - centre_xy[1], camera_xy[0] - centre_xy[0])
    return Pose2D(centre_xy[0], centre_xy[1], wrap_angle(direction - (view_rad - math.pi / 2)))


def around_angle(centre_xy: tuple[float, float], point_xy: tuple[float, float]) -> float:
    """The direction (rad) from a centre to a point: where the point stands around the centre."""
    return math.atan2(point_xy[1] - centre_xy[1], point_xy[0] - centre_xy[0])
