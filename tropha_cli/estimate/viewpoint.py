"""A continuous viewpoint between the bank's views: from the scores, the homography, and over moves.

The bank holds views a fixed spacing apart (45 degrees in the paper); the nearest bank view of a
query 20 degrees off is a coin toss. Two cues say where between two bank views the camera stands:

- the score profile: the likelihood of a view falls off with the angle to it, roughly as a
  Gaussian of spread ``SCORE_SPREAD_DEG``; the log ratio of a view's likelihood to its better
  neighbour's then places the camera between the two (a log-parabola with a known width, since the
  far neighbour rarely has inliers to fit one);
- the homography (query px -> bank px): turning the receiver by d degrees moves its matched
  surface sideways; the bank object's centre, mapped into the query, lies about
  ``SHIFT_PER_DEG * d`` object half-widths from where the bank view has it.

Both give an offset from one bank view, clipped to half the spacing (the filter's choice of view
is trusted: on COIL-100 it is the right or the neighbouring view in > 99 % of the cases). The
homography cue's weight grows with its RANSAC inliers, n / (n + ``HOMOGRAPHY_HALF_INLIERS``): a
homography fitted to many inliers (a camera near the bank view) places the camera better than
the score profile, one fitted to a dozen (a camera 20 degrees off) worse. Over
several images, a :class:`ViewpointFuser` averages the offsets each image gives for the state the
filter holds now, moved back along the orbit, weighted by that state's likelihood; the
viewpoint a track reports is the posterior's mean over that state's side
(:meth:`ViewpointFuser.fused_view_deg`).

How far the images agree is the estimate's own check: ``ViewpointFuser.spread_deg``, the
weighted spread of the images' viewpoints about their mean. A viewpoint is *settled* once at
least two images' worth agree within ``VIEW_SETTLED_DEG`` (:func:`is_settled`). On COIL-100 the
tail of the viewpoint error is the tracks whose images disagree (rotation-symmetric objects above
all, whose viewpoint their images do not show), so the spread tells a user (and the docking
procedure's reasons) when not to trust the angle.

The constants were tuned on COIL-100 objects 2..25 (README, "Measured figures").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tropha_cli.estimate.grid_filter import side_views

SCORE_SPREAD_DEG = 16.0  # fall-off of the likelihood with the viewpoint angle (tuned, see above)
SHIFT_PER_DEG = 0.010  # centre shift in object half-widths per degree of turn (tuned)
# RANSAC inliers at which the homography cue weighs as much as the score cue (tuned). The three
# constants were chosen together, on objects 2..25, as the grid point (10..40 inliers, spread
# 14..18 deg, shift 0.008..0.012) with the fewest tracks more than 12 deg off. Re-run on the
# scores of the USAC verification, with the side odds, it picks the same point (27 tracks), and
# extended below the grid's edge 7.5 inliers ties with it (27) and 5 is worse (29): 10 stays.
HOMOGRAPHY_HALF_INLIERS = 10.0
# Images agreeing within this (weighted spread, degrees) settle the viewpoint. Chosen on objects
# 2..25 as the largest of 3, 4, 6, 8, 10 deg whose settled tracks keep a p95 error <= 9 deg
# (3 deg inside the 12 deg target): 10 deg, 88 % of those tracks settled, p95 8.8 deg (with the
# cues before the inlier weight, the same rule gave 8 deg).
VIEW_SETTLED_DEG = 10.0
# Images whose weights amount to fewer than this (Kish's effective count, (sum w)^2 / sum w^2)
# cannot disagree: an image that barely matched a state (weight at the likelihood's floor) next
# to one that matched it well is one image's worth of evidence, not two.
MIN_EFFECTIVE_IMAGES = 1.5


def is_settled(spread_deg: float, settled_deg: float = VIEW_SETTLED_DEG) -> bool:
    """Whether images that disagree by ``spread_deg`` settle the viewpoint (False for NaN)."""
    return bool(spread_deg <= settled_deg)


@dataclass(frozen=True)
class ViewOffsets:
    """For one image and every state (robot, view): how far the camera stands from that bank view.

    offset_deg: (n_robots, n_views) float, degrees counter-clockwise from the state's bank view,
    within +-spacing/2. weight: (n_robots, n_views) float >= 0, the trust in it (the likelihood).
    """

    offset_deg: np.ndarray
    weight: np.ndarray


@dataclass(frozen=True)
class ViewCues:
    """How one image's offsets are read from its scores, and when images agree: the constants.

    A docking log keeps them with its settings, so that a log replays with the cues it was run
    with. ``half_inliers`` None gives the homography cue the fixed weight ``fixed_weight`` (used
    only then), as tropha had it before the weight grew with the inliers
    (:data:`FIXED_WEIGHT_CUES`).
    """

    score_spread_deg: float = SCORE_SPREAD_DEG
    shift_per_deg: float = SHIFT_PER_DEG
    half_inliers: float | None = HOMOGRAPHY_HALF_INLIERS
    fixed_weight: float = 0.6
    settled_deg: float = VIEW_SETTLED_DEG

    def to_json(self) -> dict[str, float | None]:
        return {
            "score_spread_deg": self.score_spread_deg,
            "shift_per_deg": self.shift_per_deg,
            "homography_half_inliers": self.half_inliers,
            "homography_fixed_weight": self.fixed_weight,
            "settled_deg": self.settled_deg,
        }

    @classmethod
    def from_json(cls, data: object) -> ViewCues:
        """The cues ``to_json`` wrote; ValueError naming the field when one is not a number.

        A field it lacks takes today's default (a later tropha may add some).
        """
        if not isinstance(data, dict):
            raise ValueError(f"setting view_cues must be a table of numbers, not {data!r}")
        d = cls()

        def number(key: str, default: float) -> float:
            value = data.get(key, default)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
                raise ValueError(f"setting view_cues.{key} must be a number >= 0, not {value!r}")
            return float(value)

        half = data.get("homography_half_inliers", d.half_inliers)
        return cls(
            score_spread_deg=number("score_spread_deg", d.score_spread_deg),
            shift_per_deg=number("shift_per_deg", d.shift_per_deg),
            half_inliers=None if half is None else number("homography_half_inliers", 0.0),
            fixed_weight=number("homography_fixed_weight", d.fixed_weight),
            settled_deg=number("settled_deg", d.settled_deg),
        )

    def homography_weight(self, inliers: float) -> float:
        """The homography cue's weight (0..1) against the score cue, for a state with ``inliers``."""
        if self.half_inliers is None:
            return self.fixed_weight
        return inliers / (inliers + self.half_inliers) if inliers > 0 else 0.0


DEFAULT_VIEW_CUES = ViewCues()
# The cues before the homography's weight grew with its inliers (logs without ``view_cues``).
FIXED_WEIGHT_CUES = ViewCues(
    score_spread_deg=16.0, shift_per_deg=0.008, half_inliers=None, settled_deg=8.0
)


def score_offsets_deg(
    likelihood: np.ndarray, spacing_deg: float, *, spread_deg: float = SCORE_SPREAD_DEG
) -> np.ndarray:
    """(..., n_views) offsets from each view towards its better neighbour, from a likelihood ring.

    likelihood: (..., n_views) positive (a likelihood, or a posterior over one robot's views);
    a posterior fused from n images should be passed as its n-th root (``updates`` in
    :func:`continuous_view_deg`). For a Gaussian fall-off of spread s, a camera d degrees from a
    view towards its neighbour gives log(L_view / L_neighbour) = (spacing^2 - 2 spacing d) / (2 s^2).
    """
    lik = np.maximum(np.asarray(likelihood, dtype=np.float64), 1e-300)
    left, right = np.roll(lik, 1, axis=-1), np.roll(lik, -1, axis=-1)
    side = np.where(right >= left, 1.0, -1.0)
    log_ratio = np.log(lik / np.maximum(left, right))
    half = spacing_deg / 2.0
    towards = half - spread_deg**2 * log_ratio / spacing_deg
    # Below 0 the view outscores its neighbour by more than the fall-off explains: the camera
    # stands at the view, not beyond it on the far side.
    return side * np.clip(towards, 0.0, half)


def homography_offset_deg(
    homography: np.ndarray,
    centre_px: tuple[float, float],
    half_width_px: float,
    *,
    shift_per_deg: float = SHIFT_PER_DEG,
) -> float | None:
    """Offset (degrees CCW) of the query's viewpoint from a bank view, from their homography.

    homography: (3, 3) query px -> bank px. centre_px, half_width_px: the bank view's object
    (its features' median and half their 5..95 % horizontal spread). None when the homography is
    missing or degenerate.
    """
    h = np.asarray(homography, dtype=np.float64)
    if h.shape != (3, 3) or not np.all(np.isfinite(h)) or half_width_px <= 0:
        return None
    if abs(np.linalg.det(h)) < 1e-9:
        return None
    x0, y0 = centre_px
    mapped = np.linalg.solve(h, np.array([x0, y0, 1.0]))  # the bank centre seen in the query
    if abs(mapped[2]) < 1e-9:
        return None
    # Positive when the query's viewpoint is counter-clockwise of the bank view (seen from above):
    # the bank centre then lies left of where the bank image has it (checked on rendered views).
    shift = (x0 - mapped[0] / mapped[2]) / half_width_px
    return float(shift / shift_per_deg)


def state_offsets(
    likelihood: np.ndarray,
    inliers: np.ndarray,
    homographies: np.ndarray,
    extents: np.ndarray,
    spacing_deg: float,
    *,
    cues: ViewCues = DEFAULT_VIEW_CUES,
) -> ViewOffsets:
    """Both cues combined for every state of one image.

    likelihood: (n_robots, n_views) positive. inliers: (n_robots, n_views) the RANSAC inliers
    behind each homography. homographies: (n_robots, n_views, 3, 3), NaN where a state was not
    verified. extents: (n_robots, n_views, 3) the bank views' object centre x, y and half width
    in px (NaN for a missing view; :meth:`Bank.view_extents`).
    """
    lik = np.asarray(likelihood, dtype=np.float64)
    offsets = score_offsets_deg(lik, spacing_deg, spread_deg=cues.score_spread_deg)
    half = spacing_deg / 2.0
    for r, v in zip(*np.nonzero(np.isfinite(homographies).all(axis=(2, 3))), strict=True):
        x0, y0, half_width = extents[r, v]
        if not np.isfinite(half_width):
            continue
        cue = homography_offset_deg(
            homographies[r, v], (x0, y0), half_width, shift_per_deg=cues.shift_per_deg
        )
        if cue is not None:
            weight = cues.homography_weight(float(inliers[r, v]))
            mixed = weight * cue + (1.0 - weight) * offsets[r, v]
            offsets[r, v] = float(np.clip(mixed, -half, half))
    return ViewOffsets(offsets, lik)


def continuous_view_deg(
    posterior_row: np.ndarray,
    angles_deg: Sequence[float],
    *,
    updates: int = 1,
    spread_deg: float = SCORE_SPREAD_DEG,
) -> float:
    """The viewpoint (degrees, 0..360) of one robot's row of weights, between its bank views.

    posterior_row: (n_views,) the filter's posterior (or one image's likelihood) over the
    robot's views; ``updates``: how many images it fuses (its log ratios grow with each).
    This is the score cue alone; :class:`ViewpointFuser` adds the homography cue.
    """
    row = np.asarray(posterior_row, dtype=np.float64)
    if row.ndim != 1 or row.size != len(angles_deg) or row.size < 2:
        raise ValueError(f"expected one weight per bank view ({len(angles_deg)}), got {row.shape}")
    if updates < 1:
        raise ValueError(f"updates must be >= 1 (got {updates})")
    view = int(np.argmax(row))
    spacing = 360.0 / row.size
    tempered = np.maximum(row, 1e-300) ** (1.0 / updates)
    offset = score_offsets_deg(tempered, spacing, spread_deg=spread_deg)[view]
    return float((angles_deg[view] + offset) % 360.0)


def image_view_deg(
    offsets: ViewOffsets, angles_deg: Sequence[float], robot: int, view: int
) -> float:
    """The continuous viewpoint (degrees, 0..360) of one image in the state (robot, view)."""
    return float((angles_deg[view] + offsets.offset_deg[robot, view]) % 360.0)


class ViewpointFuser:
    """The continuous viewpoint over an orbit: each image's offsets, carried along the moves.

    ``add`` an image's :class:`ViewOffsets`, ``move`` by whole bank views between images (as the
    grid filter's prediction), and ask ``view_deg`` for the state the filter settled on.
    """

    def __init__(
        self, angles_deg: Sequence[float], history: Sequence[tuple[int, ViewOffsets]] = ()
    ) -> None:
        self.angles_deg = [float(a) for a in angles_deg]
        self._images: list[tuple[int, ViewOffsets]] = list(history)  # (views moved since, offsets)

    @property
    def history(self) -> tuple[tuple[int, ViewOffsets], ...]:
        """The images so far, each with the views moved since: a fuser built from it carries on
        (the docking procedure keeps it in its immutable state)."""
        return tuple(self._images)

    def move(self, step_views: int) -> None:
        """The camera moved ``step_views`` bank views counter-clockwise around the receiver."""
        self._images = [(moved + step_views, offs) for moved, offs in self._images]

    def add(self, offsets: ViewOffsets) -> None:
        """One image's offsets, taken where the camera stands now."""
        self._images.append((0, offsets))

    def _state_offsets(self, robot: int, view: int) -> tuple[np.ndarray, np.ndarray]:
        """Each image's offset from bank view ``view`` in the state (robot, view), and its weight."""
        n = len(self.angles_deg)
        values, weights = [], []
        for moved, offs in self._images:
            then = (view - moved) % n  # where this state stood when the image was taken
            values.append(offs.offset_deg[robot, then])
            weights.append(offs.weight[robot, then])
        return np.asarray(values, dtype=np.float64), np.asarray(weights, dtype=np.float64)

    def offset_deg(self, robot: int, view: int) -> float:
        """Weighted mean offset from bank view ``view`` now, over the images so far (0 if none)."""
        values, weights = self._state_offsets(robot, view)
        return _weighted_mean(values, weights)

    def spread_deg(self, robot: int, view: int) -> float:
        """How far the images disagree on the viewpoint in (robot, view): their weighted spread
        (degrees) about :meth:`offset_deg`; NaN while they amount to fewer than
        ``MIN_EFFECTIVE_IMAGES`` (one image cannot disagree with itself)."""
        values, weights = self._state_offsets(robot, view)
        total = float(weights.sum())
        if total <= 0 or total**2 / float(np.dot(weights, weights)) < MIN_EFFECTIVE_IMAGES:
            return float("nan")
        mean = _weighted_mean(values, weights)
        return float(np.sqrt(np.dot(weights, (values - mean) ** 2) / total))

    def view_deg(self, robot: int, view: int) -> float:
        """The continuous viewpoint (degrees, 0..360) now, in the state (robot, view)."""
        return float((self.angles_deg[view] + self.offset_deg(robot, view)) % 360.0)

    def fused_view_deg(
        self, posterior: np.ndarray, robot: int, view: int, *, side_mean: bool = True
    ) -> float:
        """The viewpoint now (degrees, 0..360): the posterior's mean over the side of (robot, view).

        ``side_mean`` False: :meth:`view_deg` of the state alone (docking logs from before).
        posterior: (n_robots, n_views), the grid filter's after the images so far. The view and
        its two neighbours each place the camera at their own :meth:`view_deg`; the estimate is
        the circular mean of the three, weighted by the posterior. Why: a state's offset is
        clipped to half the spacing, so the best state's :meth:`view_deg` can never place the
        camera past the midpoint towards a neighbour, and when the filter's best state is the
        neighbour of the right one (a camera near the midpoint) the estimate stays on the wrong
        half. With fewer than two images it is :meth:`view_deg` of the state: one image's
        likelihood is broad, and its score cue has already read the neighbours' likelihoods.

        Chosen on COIL-100 objects 2..25 (README, "Measured figures"): tracks more than 12 deg
        off went from 27 to 20 (all on the right bank view now; 9 had the neighbour), against 21
        over five views, 23 over the whole ring and 57 with the posterior tempered by the number
        of images; for single images the mean over the side was worse (159 against 118).
        """
        if not side_mean or len(self._images) < 2:
            return self.view_deg(robot, view)
        side = side_views(view, len(self.angles_deg))
        weights = np.asarray(posterior, dtype=np.float64)[robot, side]
        if not weights.sum() > 0:
            return self.view_deg(robot, view)
        angles_rad = np.radians([self.view_deg(robot, u) for u in side])
        mean_rad = np.angle(np.dot(weights, np.exp(1j * angles_rad)))
        return float(np.degrees(mean_rad) % 360.0)


def _weighted_mean(values: np.ndarray, weights: np.ndarray) -> float:
    total = float(weights.sum())
    return float(np.dot(values, weights) / total) if values.size and total > 0 else 0.0
