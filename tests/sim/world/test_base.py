"""The simulated base: seeded, odometry = commands, errors of the stated size."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tropha_cli.geometry.motion import MovePlan, dead_reckon
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.sim.world.base import SimBase


def test_odometry_is_the_dead_reckoning_of_the_commands() -> None:
    base = SimBase(seed=1)
    plan = MovePlan(0.3, 0.5, -0.7)
    odometry = base.execute(plan)
    expected = dead_reckon(Pose2D(), plan)
    assert (odometry.x_m, odometry.y_m, odometry.theta_rad) == pytest.approx(
        (expected.x_m, expected.y_m, expected.theta_rad)
    )
    assert base.pose != odometry  # the true pose drifted


def test_seeded_runs_repeat() -> None:
    a, b = SimBase(seed=5), SimBase(seed=5)
    for base in (a, b):
        base.execute(MovePlan(0.2, 0.3, 0.1))
    assert a.pose == b.pose
    c = SimBase(seed=6)
    c.execute(MovePlan(0.2, 0.3, 0.1))
    assert c.pose != a.pose


def test_error_sizes_match_the_model() -> None:
    distance_errors, turn_errors = [], []
    for seed in range(2000):
        base = SimBase(seed=seed)
        base.drive(0.4)
        distance_errors.append(base.pose.x_m - 0.4)
        base = SimBase(seed=seed)
        base.turn(math.radians(90))
        turn_errors.append(base.pose.theta_rad - math.radians(90))
    assert np.std(distance_errors) == pytest.approx(0.004, rel=0.1)  # 1 % of 400 mm
    assert math.degrees(np.std(turn_errors)) == pytest.approx(1.0, rel=0.1)  # 1 deg per 90 deg
    assert abs(np.mean(distance_errors)) < 0.0005


def test_no_motion_no_error() -> None:
    base = SimBase(seed=2)
    base.execute(MovePlan(0.0, 0.0, 0.0))
    assert base.pose == Pose2D()
