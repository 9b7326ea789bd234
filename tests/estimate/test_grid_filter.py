"""The grid filter against hand-computed cases and the logic of the paper's Table 2."""

from __future__ import annotations

import numpy as np
import pytest

from tropha_cli.estimate.grid_filter import (
    GridFilter,
    degree_of_belief,
    motion_kernel,
    side_odds,
)
from tropha_cli.estimate.tracking import step_in_views, track


def test_first_update_is_the_normalised_likelihood() -> None:
    grid = GridFilter(2, 4)
    lik = np.array([[1.0, 2.0, 3.0, 4.0], [0.0, 0.0, 0.0, 10.0]])
    est = grid.update(lik)
    assert grid.posterior is not None
    np.testing.assert_allclose(grid.posterior, lik / 20.0)
    assert (est.robot, est.view) == (1, 3)
    assert est.degree_of_belief == pytest.approx(10.0 / 4.0)
    assert not est.accepted  # above the threshold, but one image is not enough (MIN_VIEWS = 2)
    assert (
        GridFilter(2, 4, min_views=1, min_side_odds=0).update(lik).accepted
    )  # the paper's rule alone


def test_acceptance_waits_for_min_views_and_resume_keeps_the_count() -> None:
    lik = np.array([[1.0, 1.0, 1.0, 10.0]])
    grid = GridFilter(1, 4, min_views=3)
    assert [grid.update(lik).accepted for _ in range(3)] == [False, False, True]
    resumed = GridFilter(1, 4, min_views=3)
    assert grid.posterior is not None
    resumed.resume(grid.posterior, 2)
    assert resumed.update(lik).accepted  # the third image: the count came along
    with pytest.raises(ValueError, match="min_views"):
        GridFilter(1, 4, min_views=0)
    with pytest.raises(ValueError, match="shape"):
        resumed.resume(np.ones((2, 4)), 1)


def test_prediction_rolls_each_robot_ring_and_never_changes_type() -> None:
    grid = GridFilter(2, 4)
    grid.update(np.array([[0.0, 0.0, 0.0, 1.0], [3.0, 0.0, 0.0, 0.0]]))
    prior = grid.predict(1)
    # Robot 0's mass at view 3 wraps to view 0; robot 1's mass at view 0 moves to view 1.
    np.testing.assert_allclose(prior, [[0.25, 0, 0, 0], [0, 0.75, 0, 0]])
    prior = grid.predict(-2)
    np.testing.assert_allclose(prior, [[0, 0, 0.25, 0], [0, 0, 0, 0.75]])


def test_update_multiplies_and_normalises() -> None:
    grid = GridFilter(1, 3)
    grid.update(np.array([[1.0, 1.0, 2.0]]))  # posterior 0.25, 0.25, 0.5
    grid.update(np.array([[3.0, 1.0, 1.0]]))  # 0.75, 0.25, 0.5 -> / 1.5
    assert grid.posterior is not None
    np.testing.assert_allclose(grid.posterior, [[0.5, 1 / 6, 1 / 3]])


def test_motion_kernel_spreads_mass_to_neighbouring_views() -> None:
    kernel = motion_kernel(45.0, 45.0, radius=1)  # one view of error = one sigma
    np.testing.assert_allclose(
        kernel, np.array([np.exp(-0.5), 1.0, np.exp(-0.5)]) / (1 + 2 * np.exp(-0.5))
    )
    grid = GridFilter(1, 8, kernel=kernel)
    grid.update(np.eye(1, 8, 2))
    prior = grid.predict(1)
    np.testing.assert_allclose(prior[0, 2:5], kernel)
    assert motion_kernel(0.0, 45.0).tolist() == [1.0]


def test_degree_of_belief_and_threshold() -> None:
    assert degree_of_belief(np.array([0.1, 0.6, 0.3])) == pytest.approx(2.0)
    assert degree_of_belief(np.array([0.0, 1.0])) == float("inf")
    with pytest.raises(ValueError, match=">= 1"):
        GridFilter(2, 8, threshold=0.9)
    with pytest.raises(ValueError, match=">= 1"):
        GridFilter(2, 8, threshold=float("nan"))
    with pytest.raises(ValueError, match="non-negative"):
        motion_kernel(float("nan"), 45.0)
    with pytest.raises(ValueError, match="not all zero"):
        GridFilter(2, 8).update(np.zeros((2, 8)))


def test_paper_table_2_logic() -> None:
    """Step 1 picks R2/135 with DoB 13/11 = 1.1818 < 1.8; moving -45 deg twice settles on R2/225, R2/180."""
    views = [0, 45, 90, 135, 180, 225, 270, 315]
    n_robots = 4
    floor = np.ones((n_robots, 8))
    step1 = floor.copy()
    step1[1, views.index(135)] = 13.0  # the wrong but most similar view
    step1[1, views.index(270)] = 11.0  # the truth
    step2 = floor.copy()
    step2[1, views.index(225)] = 6.0
    step2[1, views.index(90)] = 2.0  # where the wrong hypothesis would now be
    step3 = floor.copy()
    step3[1, views.index(180)] = 8.0
    trace = track(
        [step1, step2, step3],
        step_views=-1,
        threshold=1.8,
        min_views=1,
        min_side_odds=0,  # the paper's rule
        stop_when_accepted=False,
    )
    assert [(s.robot, views[s.view]) for s in trace] == [(1, 135), (1, 225), (1, 180)]
    assert trace[0].degree_of_belief == pytest.approx(1.1818, abs=1e-4)
    assert [s.accepted for s in trace] == [False, True, True]


def test_track_stops_when_accepted_and_bridges_missing_images() -> None:
    # the side odds are off: on a ring of four views every side overlaps the others (tested below)
    strong = np.ones((1, 4))
    strong[0, 0] = 10.0
    assert len(track([strong, strong, strong], 1, min_views=1, min_side_odds=0)) == 1
    assert (
        len(track([strong, strong, strong], 0, min_side_odds=0)) == 2
    )  # confirmed from a second view
    weak = np.ones((1, 4))
    weak[0, 1] = 1.5
    later = np.ones((1, 4))
    later[0, 3] = 1.5  # two moves after view 1
    trace = track([weak, None, later], 1, min_views=1, min_side_odds=0)
    assert [s.step for s in trace] == [1, 3]
    assert trace[-1].view == 3
    assert trace[-1].degree_of_belief == pytest.approx(1.5 * 1.5)


def test_step_in_views() -> None:
    assert step_in_views(90.0, 45.0) == 2
    assert step_in_views(-45.0, 45.0) == -1
    with pytest.raises(ValueError, match="whole number"):
        step_in_views(30.0, 45.0)
    with pytest.raises(ValueError, match="whole number"):
        step_in_views(float("inf"), 45.0)


def test_side_odds_weigh_sides_not_states() -> None:
    p = np.zeros((1, 8))
    p[0, [0, 1, 4]] = [0.5, 0.45, 0.05]  # the runner-up is the neighbour: the same side
    assert degree_of_belief(p) == pytest.approx(0.5 / 0.45)
    assert side_odds(p, 0, 0) == pytest.approx(0.95 / 0.05)
    p[0, [1, 4]] = [0.05, 0.45]  # the runner-up is the far side: a receiver alike from both
    assert side_odds(p, 0, 0) == pytest.approx(0.55 / 0.45)
    # The rival is the best window of three views elsewhere, here 3..5 of robot 0 (0.35); a
    # window overlapping the estimate's side counts only its views outside it.
    p = np.zeros((2, 8))
    p[0, [0, 2, 3, 5]] = [0.4, 0.1, 0.2, 0.15]
    p[1, 0] = 0.15  # another robot's side counts too
    assert side_odds(p, 0, 0) == pytest.approx(0.4 / 0.35)
    assert side_odds(np.array([[0.7, 0.3]]), 0, 0) == float("inf")  # two views: one side


def test_a_receiver_alike_from_two_sides_waits_for_the_side_odds() -> None:
    two_sided = np.ones((1, 8))
    two_sided[0, [0, 4]] = [20.0, 10.0]  # DoB 2 after one image, the far side half as likely
    est = GridFilter(1, 8, min_views=1).update(two_sided)
    assert est.degree_of_belief == pytest.approx(2.0) and not est.accepted
    assert est.side_odds == pytest.approx(22.0 / 12.0)
    assert GridFilter(1, 8, min_views=1, min_side_odds=0).update(two_sided).accepted
    # The same view again (step 0): side odds (20^k + 2) / (10^k + 2) reach 19 at k = 5.
    trace = track([two_sided] * 8, 0, settle_views=False)
    assert [s.step for s in trace] == [1, 2, 3, 4, 5] and trace[-1].accepted
    assert trace[3].side_odds == pytest.approx(160002 / 10002)
    assert track([two_sided] * 8, 0, settle_views=False, min_side_odds=0)[-1].step == 2
    with pytest.raises(ValueError, match="side odds"):
        GridFilter(1, 8, min_side_odds=float("nan"))
