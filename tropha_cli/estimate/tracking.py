"""Tracking a receiver over several views: the grid filter fed one image per viewpoint step.

Beside the filter's discrete state (robot, bank view), each step carries a continuous viewpoint:
the offsets each image gives (:mod:`tropha_cli.estimate.viewpoint`), fused along the moves.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from tropha_cli.estimate.grid_filter import DOB_THRESHOLD, MIN_VIEWS, GridFilter
from tropha_cli.estimate.viewpoint import (
    ViewOffsets,
    ViewpointFuser,
    continuous_view_deg,
    is_settled,
)


@dataclass(frozen=True)
class TrackStep:
    """The filter's estimate after one image (step counts from 1).

    view_deg: the continuous viewpoint (degrees, 0..360) in the state (robot, view): from the
    images' offsets when they were given, else from the posterior's score profile alone.
    view_spread_deg: how far the images disagree on it (:meth:`ViewpointFuser.spread_deg`; NaN
    while the images with offsets amount to one); ``view_settled`` when within
    ``VIEW_SETTLED_DEG``.
    """

    step: int
    robot: int
    view: int
    probability: float
    degree_of_belief: float
    accepted: bool
    view_deg: float
    view_spread_deg: float = float("nan")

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
    step_views: int,
    *,
    threshold: float = DOB_THRESHOLD,
    min_views: int = MIN_VIEWS,
    kernel: np.ndarray | None = None,
    stop_when_accepted: bool = True,
    offsets: Sequence[ViewOffsets | None] | None = None,
    angles_deg: Sequence[float] | None = None,
) -> list[TrackStep]:
    """Fuse the likelihoods of images taken ``step_views`` viewpoints apart; one TrackStep each.

    ``None`` stands for a step without a usable image: the filter predicts the move and carries
    its belief on, with no update (a lost frame must not end the search).

    With ``stop_when_accepted`` the trace ends at the first accepted step (degree of belief at the
    threshold, at least ``min_views`` images fused), as the robot would stop moving around the
    receiver there.

    ``offsets`` (one per likelihood, None where there is none) feed the continuous viewpoint;
    ``angles_deg`` are the bank's viewpoints (default: evenly from 0).
    """
    trace: list[TrackStep] = []
    grid: GridFilter | None = None
    pending_views = 0  # moves made since the last image
    fuser: ViewpointFuser | None = None
    for step, lik in enumerate(likelihoods, start=1):
        if lik is None:
            pending_views += step_views
            continue
        lik = np.asarray(lik, dtype=np.float64)
        if grid is None or fuser is None:
            grid = GridFilter(*lik.shape, threshold=threshold, kernel=kernel, min_views=min_views)
            angles = angles_deg or [i * 360.0 / lik.shape[1] for i in range(lik.shape[1])]
            fuser = ViewpointFuser(angles)
        else:
            grid.predict(pending_views + step_views)
            fuser.move(pending_views + step_views)
        pending_views = 0
        est = grid.update(lik)
        image_offsets = offsets[step - 1] if offsets is not None else None
        spread_deg = float("nan")
        if image_offsets is not None:  # as the docking procedure: fused when the image has some
            fuser.add(image_offsets)
            view_deg = fuser.view_deg(est.robot, est.view)
            spread_deg = fuser.spread_deg(est.robot, est.view)
        else:
            assert grid.posterior is not None
            view_deg = continuous_view_deg(grid.posterior[est.robot], angles, updates=grid.steps)
        trace.append(
            TrackStep(
                step,
                est.robot,
                est.view,
                est.probability,
                est.degree_of_belief,
                est.accepted,
                view_deg,
                spread_deg,
            )
        )
        if est.accepted and stop_when_accepted:
            break
    return trace
