"""Tracking a receiver over several views: the grid filter fed one image per viewpoint step.

Beside the filter's discrete state (robot, bank view), each step carries a continuous viewpoint:
the offsets each image gives (:mod:`tropha_cli.estimate.viewpoint`), fused along the moves.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from tropha_cli.estimate.grid_filter import DOB_THRESHOLD, MIN_VIEWS, SIDE_ODDS, GridFilter
from tropha_cli.estimate.viewpoint import (
    VIEW_SETTLED_DEG,
    ViewOffsets,
    ViewpointFuser,
    continuous_view_deg,
    is_settled,
)


@dataclass(frozen=True)
class TrackStep:
    """The filter's estimate after one image (step counts from 1).

    view_deg: the continuous viewpoint (degrees, 0..360): from the images' offsets when they
    were given (from the second image on the posterior's mean over the side of (robot, view),
    :meth:`ViewpointFuser.fused_view_deg`), else from the posterior's score profile alone.
    view_spread_deg: how far the images disagree on the viewpoint in the state (robot, view)
    itself (:meth:`ViewpointFuser.spread_deg`; NaN while the images with offsets amount to
    one); ``view_settled`` when within
    ``VIEW_SETTLED_DEG``. side_odds: the estimate's side against the likeliest other
    (:func:`~tropha_cli.estimate.grid_filter.side_odds`).
    """

    step: int
    robot: int
    view: int
    probability: float
    degree_of_belief: float
    accepted: bool
    view_deg: float
    view_spread_deg: float = float("nan")
    side_odds: float = float("inf")

    @property
    def view_settled(self) -> bool:
        """Whether the images agree on the viewpoint within ``VIEW_SETTLED_DEG``."""
        return is_settled(self.view_spread_deg)


def step_in_views(step_deg: float, spacing_deg: float) -> int:
    """The move between images in bank viewpoints; ValueError unless a whole number of them."""
    steps = step_deg / spacing_deg
    if not math.isfinite(steps) or abs(steps - round(steps)) > 1e-6:
        raise ValueError(
            f"a step of {step_deg:g} degrees is not a whole number of bank viewpoints ({spacing_deg:g} apart)"
        )
    return int(round(steps))


def track(
    likelihoods: Iterable[np.ndarray | None],
    step_views: int | Sequence[int],
    *,
    threshold: float = DOB_THRESHOLD,
    min_views: int = MIN_VIEWS,
    min_side_odds: float = SIDE_ODDS,
    kernel: np.ndarray | None = None,
    stop_when_accepted: bool = True,
    offsets: Sequence[ViewOffsets | None] | None = None,
    angles_deg: Sequence[float] | None = None,
    settle_views: bool = True,
    side_mean: bool = True,
) -> list[TrackStep]:
    """Fuse the likelihoods of images taken ``step_views`` viewpoints apart; one TrackStep each.

    ``step_views`` is one step for every move, or a step per image: the move before it (the
    first image's is not used), as odometry gives them.

    ``None`` stands for a step without a usable image: the filter predicts the move and carries
    its belief on, with no update (a lost frame must not end the search).

    With ``stop_when_accepted`` the trace ends at the first accepted step, as the robot would stop
    moving around the receiver there. An estimate is *confident* at the degree of belief's
    threshold after at least ``min_views`` images, its side at ``min_side_odds`` against any other
    (:class:`~tropha_cli.estimate.grid_filter.GridFilter`); with ``settle_views`` it is accepted
    once the images also settle its viewpoint, or at the last image (:func:`accepts`), else when
    confident.

    ``offsets`` (one per likelihood, None where there is none) feed the continuous viewpoint:
    with ``side_mean`` the posterior's mean over the estimate's side
    (:meth:`ViewpointFuser.fused_view_deg`), else the estimate's own state's.
    ``angles_deg`` are the bank's viewpoints (default: evenly from 0).
    """
    trace: list[TrackStep] = []
    grid: GridFilter | None = None
    pending_views = 0  # moves made since the last image
    fuser: ViewpointFuser | None = None
    likelihoods = list(likelihoods)
    was_confident = False

    def moved(step: int) -> int:
        return step_views if isinstance(step_views, int) else int(step_views[step - 1])

    for step, lik in enumerate(likelihoods, start=1):
        if lik is None:
            pending_views += moved(step)
            continue
        lik = np.asarray(lik, dtype=np.float64)
        if grid is None or fuser is None:
            grid = GridFilter(
                *lik.shape,
                threshold=threshold,
                kernel=kernel,
                min_views=min_views,
                min_side_odds=min_side_odds,
            )
            angles = angles_deg or [i * 360.0 / lik.shape[1] for i in range(lik.shape[1])]
            fuser = ViewpointFuser(angles)
        else:
            grid.predict(pending_views + moved(step))
            fuser.move(pending_views + moved(step))
        pending_views = 0
        est = grid.update(lik)
        assert grid.posterior is not None
        image_offsets = offsets[step - 1] if offsets is not None else None
        spread_deg = float("nan")
        if image_offsets is not None:  # as the docking procedure: fused when the image has some
            fuser.add(image_offsets)
            view_deg = fuser.fused_view_deg(
                grid.posterior, est.robot, est.view, side_mean=side_mean
            )
            spread_deg = fuser.spread_deg(est.robot, est.view)
        else:
            view_deg = continuous_view_deg(grid.posterior[est.robot], angles, updates=grid.steps)
        accepted = est.accepted
        if settle_views and image_offsets is not None:
            last = step == len(likelihoods)
            accepted = accepts(est.accepted, was_confident, spread_deg, last_view=last)
        was_confident = was_confident or est.accepted
        trace.append(
            TrackStep(
                step,
                est.robot,
                est.view,
                est.probability,
                est.degree_of_belief,
                accepted,
                view_deg,
                spread_deg,
                est.side_odds,
            )
        )
        if accepted and stop_when_accepted:
            break
    return trace


def accepts(
    confident: bool,
    was_confident: bool,
    spread_deg: float,
    *,
    last_view: bool,
    settled_deg: float = VIEW_SETTLED_DEG,
) -> bool:
    """Whether an estimate is accepted when its viewpoint must settle too.

    confident: its degree of belief is at the threshold after enough images (and, for the
    docking procedure, on enough inliers); was_confident: an earlier estimate of this search was.
    A confident estimate is accepted once the images agree on its viewpoint (``spread_deg``
    within ``settled_deg``). While they disagree the search looks again, up to its last view
    (a full turn); there it accepts whatever the images say of the viewpoint, if any estimate of
    the search was confident: the type was decided, and no view is left to settle the angle.
    On COIL-100 (objects 2..25) this took the tracked viewpoint's p95 from 11.2 to 9.9 deg for
    0.23 more images per track (README, "Measured figures").
    """
    if confident and is_settled(spread_deg, settled_deg):
        return True
    return last_view and (confident or was_confident)
