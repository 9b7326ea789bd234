"""The grid Bayesian filter over (robot type, viewpoint) and its degree of belief.

Paper section 3.2.2, with the equations its text lost (docs/design.md, "Grid filter", after Arulampalam et al. 2002):

- initial:    w_0|0 = normalised likelihood of the first image against each state;
- prediction: after moving ``s`` viewpoint steps around the receiver, each robot type's ring of
  viewpoints is rolled by ``s`` and blurred by a circular motion kernel (the robot type never
  changes); an exact move is the paper's Kronecker delta;
- update:     w_k|k = w_k|k-1 * L(z_k | x) / sum(w_k|k-1 * L(z_k | x));
- degree of belief (DoB) = largest posterior / second largest; accept when DoB >= threshold,
  and (tropha's additions) not before ``min_views`` images were fused, and not while another
  side of a robot is still nearly as likely (``side_odds``, below).

Why a second view (``MIN_VIEWS``): the paper accepts whenever the DoB reaches 1.8, which on
COIL-100 happens after the first image on two thirds of the tracks; one image 20 degrees from two
bank views then decides the viewpoint alone, and twins (the docking world's R1 and R2) look alike
from one side. Chosen on COIL-100 objects 2..25 only (README, "Measured figures"): a second
image raised tracking (type + nearest bank view) from 0.967 to 0.973 and near-grid tracking from
0.997 to 1.000 (tracks of up to a full turn), for 0.7 more images per track on average; a third
one added 0.001 for 0.9 more.

Why the side odds (``SIDE_ODDS``): the DoB compares single states, and the runner-up is most often
the best view's neighbour, the same side of the receiver seen from between two bank views. A
receiver that looks alike from two sides (a can printed twice, a mirror-symmetric part) can pass
the DoB test with the wrong side, and the coil side reached from it is wrong by 90 degrees or
more. :func:`side_odds` weighs sides instead: the estimate's view with its two neighbours against
the likeliest three neighbouring views elsewhere (any robot). The threshold is 19, a side at
least 95 % likely against its rival: the viewpoint target (p95) allows 5 % of the estimates to
miss, so a rival side more likely than that is not settled. This was set from that reasoning,
not fitted; on COIL-100 objects 2..25 it cut the tracks more than 12 deg off from 39 to 27 for
0.45 more images per track, on 26..50 from 148 to 129 (README, "Measured figures"). 0 turns the
test off (older logs).

filterpy's ``discrete_bayes`` is 1-D, so the prediction runs per robot type along its ring.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.discrete_bayes import predict as _predict_ring
from filterpy.discrete_bayes import update as _update

DOB_THRESHOLD = 1.8  # paper, section 4 (Table 2)
MIN_VIEWS = 2  # images fused before an estimate may be accepted (see above)
SIDE_ODDS = 19.0  # the estimate's side against the likeliest other side (see above)


def motion_kernel(error_deg: float, spacing_deg: float, radius: int = 2) -> np.ndarray:
    """A circular Gaussian kernel over viewpoint offsets -radius..radius for a move error (1 sigma).

    error_deg = 0 gives the Kronecker delta (exact motion).
    """
    if not (np.isfinite(error_deg) and error_deg >= 0):
        raise ValueError(f"the motion error must be a non-negative number (got {error_deg!r})")
    if error_deg == 0:
        return np.array([1.0])
    offsets = np.arange(-radius, radius + 1, dtype=np.float64)
    sigma_views = error_deg / spacing_deg
    kernel = np.exp(-0.5 * (offsets / sigma_views) ** 2)
    return kernel / kernel.sum()


def degree_of_belief(posterior: np.ndarray) -> float:
    """Largest / second largest weight (inf when only one state has weight)."""
    flat = np.sort(np.asarray(posterior, dtype=np.float64).ravel())
    if flat.size < 2:
        return float("inf")
    best, second = flat[-1], flat[-2]
    return float("inf") if second <= 0 else float(best / second)


def side_views(view: int, n_views: int) -> list[int]:
    """A view's side of the receiver: the view and the two beside it on the ring (each once when
    the ring has fewer than three views)."""
    return sorted({(view + s) % n_views for s in (-1, 0, 1)})


def side_odds(posterior: np.ndarray, robot: int, view: int) -> float:
    """Odds of the side (``view`` and its two neighbours) of ``robot`` against the likeliest other.

    posterior: (n_robots, n_views) weights. The rival is the largest sum of three neighbouring
    views (of any robot) once the estimate's own three are left out; inf when nothing is left.
    """
    p = np.asarray(posterior, dtype=np.float64)
    n_views = p.shape[1]
    own = side_views(view, n_views)
    others = p.copy()
    others[robot, own] = 0.0
    # every sum of three neighbouring views, of every robot: the rolls by view 0's side
    rival = float(sum(np.roll(others, s, axis=1) for s in side_views(0, n_views)).max())
    mine = float(p[robot, own].sum())
    return float("inf") if rival <= 0 else mine / rival


@dataclass(frozen=True)
class Estimate:
    """The filter's best state after a step."""

    robot: int
    view: int
    probability: float
    degree_of_belief: float
    accepted: bool
    side_odds: float = float("inf")  # :func:`side_odds` of the best state


class GridFilter:
    """Discrete Bayes filter on an (n_robots, n_views) grid of (robot type, viewpoint) states."""

    def __init__(
        self,
        n_robots: int,
        n_views: int,
        *,
        threshold: float = DOB_THRESHOLD,
        kernel: np.ndarray | None = None,
        min_views: int = MIN_VIEWS,
        min_side_odds: float = SIDE_ODDS,
    ) -> None:
        if not threshold >= 1.0:  # also refuses nan
            raise ValueError(f"the degree-of-belief threshold must be >= 1 (got {threshold:g})")
        if min_views < 1:
            raise ValueError(f"min_views must be >= 1 (got {min_views})")
        if not min_side_odds >= 0.0:
            raise ValueError(f"the side odds must be >= 0 (got {min_side_odds:g})")
        self.shape = (n_robots, n_views)
        self.threshold = threshold
        self.min_views = min_views
        self.min_side_odds = min_side_odds
        self.kernel = np.array([1.0]) if kernel is None else np.asarray(kernel, dtype=np.float64)
        self.posterior: np.ndarray | None = None
        self.steps = 0

    def resume(self, posterior: np.ndarray, steps: int) -> None:
        """Carry on from a posterior that fused ``steps`` images (a stored filter's state)."""
        posterior = np.asarray(posterior, dtype=np.float64)
        if posterior.shape != self.shape:
            raise ValueError(
                f"posterior shape {posterior.shape} does not match the grid {self.shape}"
            )
        self.posterior = posterior.copy()
        self.steps = steps

    def predict(self, step_views: int) -> np.ndarray:
        """Prior after moving ``step_views`` viewpoints around the receiver (counter-clockwise > 0)."""
        if self.posterior is None:
            raise RuntimeError("predict() before the first update()")
        prior = np.empty_like(self.posterior)
        for r in range(self.shape[0]):
            prior[r] = _predict_ring(self.posterior[r], step_views, self.kernel, mode="wrap")
        self.posterior = prior / prior.sum()
        return self.posterior

    def update(self, likelihood: np.ndarray) -> Estimate:
        """Fuse one image's likelihood (n_robots, n_views); the first call initialises the filter."""
        lik = np.asarray(likelihood, dtype=np.float64)
        if lik.shape != self.shape:
            raise ValueError(f"likelihood shape {lik.shape} does not match the grid {self.shape}")
        if np.any(lik < 0) or not np.all(np.isfinite(lik)) or lik.sum() <= 0:
            raise ValueError("the likelihood must be finite, non-negative and not all zero")
        if self.posterior is None:
            self.posterior = lik / lik.sum()  # w_0|0: the normalised similarity of the first image
        else:
            self.posterior = np.asarray(_update(lik.ravel(), self.posterior.ravel())).reshape(
                self.shape
            )
        self.steps += 1
        return self.estimate()

    def estimate(self) -> Estimate:
        """The most probable state, its probability, the degree of belief and the acceptance.

        Accepted: the degree of belief reached the threshold, ``min_views`` images were fused
        and the side odds reached ``min_side_odds``.
        """
        if self.posterior is None:
            raise RuntimeError("estimate() before the first update()")
        flat = int(np.argmax(self.posterior))
        robot, view = divmod(flat, self.shape[1])
        dob = degree_of_belief(self.posterior)
        odds = side_odds(self.posterior, robot, view)
        accepted = (
            dob >= self.threshold and self.steps >= self.min_views and odds >= self.min_side_odds
        )
        return Estimate(robot, view, float(self.posterior.flat[flat]), dob, accepted, odds)
