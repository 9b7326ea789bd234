"""Rotate / go-straight / rotate plans and dead reckoning."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tropha_cli.geometry.motion import MIN_STRAIGHT_M, dead_reckon, plan_move
from tropha_cli.geometry.transforms import Pose2D

ORIGIN = Pose2D()


def test_plan_to_a_diagonal_point() -> None:
    plan = plan_move(Pose2D(1.0, 1.0, 0.0))
    assert math.degrees(plan.rotate1_rad) == pytest.approx(45.0)
    assert plan.straight_m == pytest.approx(math.sqrt(2))
    assert math.degrees(plan.rotate2_rad) == pytest.approx(-45.0)


def test_plan_for_a_pure_turn_does_not_drive() -> None:
    plan = plan_move(Pose2D(0.0, 0.0, math.radians(30)))
    assert (plan.rotate1_rad, plan.straight_m) == (0.0, 0.0)
    assert plan.rotate2_rad == pytest.approx(math.radians(30))
    tiny = plan_move(Pose2D(MIN_STRAIGHT_M / 2, 0.0, 0.1))
    assert tiny.straight_m == 0.0 and tiny.rotate1_rad == 0.0


def test_reverse_avoids_turning_around() -> None:
    behind = Pose2D(-1.0, 0.0, 0.0)
    forward = plan_move(behind)
    assert abs(forward.rotate1_rad) == pytest.approx(math.pi)
    reverse = plan_move(behind, allow_reverse=True)
    assert reverse.straight_m == pytest.approx(-1.0)
    assert reverse.total_turn_rad == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("allow_reverse", [False, True])
def test_dead_reckoning_of_a_plan_reaches_its_target(allow_reverse: bool) -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        x_m, y_m = rng.uniform(-1, 1, 2)
        target = Pose2D(float(x_m), float(y_m), float(rng.uniform(-math.pi, math.pi)))
        plan = plan_move(target, allow_reverse=allow_reverse)
        assert abs(plan.rotate1_rad) <= math.pi and abs(plan.rotate2_rad) <= math.pi
        if allow_reverse:
            assert plan.total_turn_rad <= plan_move(target).total_turn_rad + 1e-12
        reached = dead_reckon(ORIGIN, plan)
        assert reached.x_m == pytest.approx(target.x_m, abs=1e-12)
        assert reached.y_m == pytest.approx(target.y_m, abs=1e-12)
        assert math.cos(reached.theta_rad - target.theta_rad) == pytest.approx(1.0)


@pytest.mark.parametrize("point", [(-254.9, -128.3, -26.5), (262.3, -160.7, 36.6)], ids=["A", "B"])
def test_paper_points_plan_and_reach(point: tuple[float, float, float]) -> None:
    # The docking pose seen from the paper's points; plan there and back from a non-origin pose.
    x_mm, y_mm, theta_deg = point
    dock_from_point = Pose2D(x_mm / 1000, y_mm / 1000, math.radians(theta_deg)).inverse()
    start = Pose2D(0.5, -0.3, 1.0)
    plan = plan_move(dock_from_point)
    assert abs(plan.straight_m) == pytest.approx(math.hypot(x_mm, y_mm) / 1000)
    reached = dead_reckon(start, plan).relative_to(start)
    assert (reached.x_m, reached.y_m) == pytest.approx((dock_from_point.x_m, dock_from_point.y_m))
    total = math.degrees(plan.rotate1_rad + plan.rotate2_rad)
    assert total == pytest.approx(-theta_deg)
