"""Similarity of a query image to every bank state: FLANN matching, ratio test, RANSAC inliers.

Two paths give the same kind of score (homography RANSAC inliers, the paper's section 4):

- :meth:`BankMatcher.score` (default) searches one FLANN index over all bank descriptors, lets
  each query descriptor vote for the bank images among its nearest neighbours, and verifies only
  the best ``shortlist`` images geometrically, with the correspondences found by that one search.
  Its cost barely grows with the bank: the search visits a fixed number of FLANN leaves
  (``checks``) and RANSAC runs on a fixed shortlist.
- :meth:`BankMatcher.score_exhaustive` is the paper's method: a FLANN match, ratio test and
  (classic) RANSAC against every bank image in turn. It is the baseline the fast path is
  measured against.

A score is a similarity, not a probability: :func:`likelihood_from_similarity` maps it to one.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import cv2
import numpy as np

from tropha_cli.bank.features import FeatureExtractor, Features
from tropha_cli.bank.model import Bank
from tropha_cli.estimate.viewpoint import DEFAULT_VIEW_CUES, ViewCues, ViewOffsets, state_offsets

RANSAC_REPROJ_PX = 5.0  # paper, section 4
LOWE_RATIO = 0.7  # Lowe's ratio test, as in the paper's FLANN matching
MIN_MATCHES = 4  # a homography needs four correspondences
FLANN_INDEX_KDTREE = 1
FLANN_INDEX_LSH = 6
FLANN_SEED = 0
# How a shortlisted bank image is verified: cv2.findHomography's method. "usac_fast" is OpenCV's
# USAC framework with its fast settings (RANSAC with local optimisation); "ransac" the classic
# RANSAC that tropha used before, and the paper's method (``score_exhaustive``) always uses.
# Chosen on COIL-100 objects 2..25: the same single-view type accuracy, more right nearest views
# (0.908 against 0.904), a tracked viewpoint p95 of 9.0 deg against 9.3, and about 1 ms less per
# query (README, "Measured figures"). Both are deterministic (the same inliers in every process
# and with any number of OpenCV threads, checked on 400 COIL-100 queries).
RANSAC_METHODS = {"ransac": cv2.RANSAC, "usac_fast": cv2.USAC_FAST}


@dataclass(frozen=True)
class MatchConfig:
    """Parameters of the matching; the defaults are the measured ones in the README."""

    ratio: float = LOWE_RATIO
    ransac_px: float = RANSAC_REPROJ_PX
    shortlist: int = 20  # bank images verified geometrically per query
    neighbours: int = 10  # nearest bank descriptors retrieved per query descriptor
    checks: int = 64  # FLANN leaves visited per search: the speed / recall trade-off
    ransac: str = "usac_fast"  # the shortlist's verification (RANSAC_METHODS)

    def __post_init__(self) -> None:
        if self.ransac not in RANSAC_METHODS:
            raise ValueError(
                f"unknown RANSAC method {self.ransac!r}; choose one of {', '.join(RANSAC_METHODS)}"
            )


@dataclass(frozen=True)
class Scores:
    """Scores of one query against every bank state.

    inliers: (n_robots, n_views) int, RANSAC inliers (0 for states not verified or missing).
    verified: (n_robots, n_views) bool, which states were verified geometrically.
    votes: (n_robots, n_views) float, index votes (the fast path only; zeros otherwise).
    n_features: features in the query image.
    homographies: (n_robots, n_views, 3, 3) float64, the RANSAC homography from the query's
    pixels to the bank image's pixels of each verified state (NaN where none was found): where
    the receiver is in the query image and how large, for the docking procedure's range and
    bearing.
    """

    inliers: np.ndarray
    verified: np.ndarray
    votes: np.ndarray
    n_features: int
    homographies: np.ndarray

    @property
    def similarity(self) -> np.ndarray:
        """(n_robots, n_views) float: inliers, with the votes as a tie-breaker below one inlier."""
        top = float(self.votes.max()) if self.votes.size else 0.0
        return self.inliers + 0.5 * self.votes / (top + 1.0)


def likelihood_from_similarity(similarity: np.ndarray, *, floor: float = 1.0) -> np.ndarray:
    """Map similarity scores (inlier counts) to a likelihood ``similarity + floor``.

    The floor keeps every state alive, so one bad frame cannot zero it forever (docs/design.md, "Similarity score").
    Tempering (a power < 1) or a larger floor moved the COIL-100 tracking accuracy by < 0.5 %.
    """
    if floor <= 0:
        raise ValueError("the likelihood floor must be positive")
    return np.asarray(similarity, dtype=np.float64) + floor


TYPE_VIEWS = 3  # views whose scores decide the robot type of one image (tuned on COIL 2..25)


def best_state(similarity: np.ndarray, *, type_views: int = TYPE_VIEWS) -> tuple[int, int]:
    """The single-image estimate (robot, view) from (n_robots, n_views) similarities.

    The robot type is the one whose ``type_views`` best views score highest together: a camera
    between two bank views matches both, and a look-alike robot rarely matches several of its
    views as well (on COIL-100 objects 2..25 this left 5 type errors where the single best
    state left 10). The view is that robot's best view.
    """
    sim = np.asarray(similarity, dtype=np.float64)
    k = max(1, min(type_views, sim.shape[1]))
    robot = int(np.argmax(np.sort(sim, axis=1)[:, -k:].sum(axis=1)))
    return robot, int(np.argmax(sim[robot]))


def _flann_params(binary: bool) -> dict:
    if binary:
        return {
            "algorithm": FLANN_INDEX_LSH,
            "table_number": 6,
            "key_size": 12,
            "multi_probe_level": 1,
        }
    return {"algorithm": FLANN_INDEX_KDTREE, "trees": 4}


class BankMatcher:
    """Scores query features against a bank; builds its FLANN index once, on first use."""

    def __init__(self, bank: Bank, config: MatchConfig | None = None) -> None:
        self.bank = bank
        self.config = config or MatchConfig()
        self._binary = bank.detector.binary
        self._states = np.array([bank.state_of(e) for e in bank.entries], dtype=np.int64)
        counts = [len(e.features) for e in bank.entries]
        self._owner = np.repeat(np.arange(len(bank.entries)), counts)
        self._points = (
            np.concatenate([e.features.points_px for e in bank.entries])
            if bank.entries
            else np.zeros((0, 2), np.float32)
        )
        self._index: cv2.flann_Index | None = None
        self._image_matchers: list[cv2.DescriptorMatcher | None] | None = None
        self._extractor = FeatureExtractor(bank.detector)
        self._extents: np.ndarray | None = None  # Bank.view_extents, computed on first use

    def configured(self, config: MatchConfig) -> BankMatcher:
        """This matcher with other settings, sharing the bank's FLANN index (built once)."""
        if config == self.config:
            return self
        self.build_index()
        other = copy.copy(self)
        other.config = config
        return other

    def view_offsets(
        self, scores: Scores, likelihood: np.ndarray, *, cues: ViewCues = DEFAULT_VIEW_CUES
    ) -> ViewOffsets:
        """Where between the bank views each state puts the camera, for one image's ``scores``
        and their ``likelihood`` (:func:`~tropha_cli.estimate.viewpoint.state_offsets`)."""
        if self._extents is None:
            self._extents = self.bank.view_extents()
        return state_offsets(
            likelihood,
            scores.inliers,
            scores.homographies,
            self._extents,
            self.bank.view_spacing_deg,
            cues=cues,
        )

    def score_image(self, image: np.ndarray, *, exhaustive: bool = False) -> Scores:
        """Extract the features of ``image`` with the bank's detector and score them.

        exhaustive: verify every bank image (the paper's method) instead of the shortlist.
        """
        features = self._extractor.extract(image)
        return self.score_exhaustive(features) if exhaustive else self.score(features)

    # -- the fast path ---------------------------------------------------------------------
    def build_index(self) -> None:
        """Build the FLANN index over all bank descriptors (done lazily by :meth:`score`)."""
        if self._index is None:
            descriptors = np.concatenate([e.features.descriptors for e in self.bank.entries])
            # FLANN's randomised KD-trees draw from OpenCV's global RNG: seed it, so that one
            # bank always gives the same index (a replay must reproduce every score).
            cv2.setRNGSeed(FLANN_SEED)
            self._index = cv2.flann_Index(descriptors, _flann_params(self._binary))

    def score(self, query: Features) -> Scores:
        """Score ``query`` against the bank: one index search, votes, then RANSAC on a shortlist."""
        cfg = self.config
        n_entries = len(self.bank.entries)
        inliers = np.zeros(self.bank.n_robots * self.bank.n_views, dtype=np.int64)
        verified = np.zeros_like(inliers, dtype=bool)
        homographies = np.full((inliers.size, 3, 3), np.nan)
        state_votes = np.zeros(inliers.shape, dtype=np.float64)
        n = len(query)
        k = min(cfg.neighbours, len(self._owner))
        if n < MIN_MATCHES or k < 2:
            return self._scores(inliers, verified, state_votes, n, homographies)
        self.build_index()
        assert self._index is not None
        idx, dist = self._index.knnSearch(query.descriptors, k, params={"checks": cfg.checks})
        # LSH (ORB) returns index -1 (distance INT_MAX) where it found fewer than k neighbours;
        # a -1 must not index the last bank descriptor. The KD-tree always finds k.
        found = idx >= 0
        idx = np.where(found, idx, 0).astype(np.int64)
        dist = dist.astype(np.float64) if self._binary else np.sqrt(np.maximum(dist, 0.0))
        dist = np.where(found, dist, 0.0)
        owner = np.where(found, self._owner[idx], -1)  # (n, k) bank entry of each neighbour
        # Each query descriptor votes once for each bank image among its neighbours, more for nearer ones.
        first = found.copy()
        for j in range(1, k):
            first[:, j] &= ~(owner[:, :j] == owner[:, j : j + 1]).any(axis=1)
        weight = np.broadcast_to(1.0 / (1.0 + np.arange(k)), owner.shape)
        votes = np.bincount(owner[first], weights=weight[first], minlength=n_entries)
        state_votes[self._states] = votes
        shortlist = np.argsort(-votes, kind="stable")[: cfg.shortlist]
        shortlist = shortlist[votes[shortlist] > 0]
        rows = np.arange(n)
        farthest = dist.max(axis=1)  # the k-th distance, or the farthest neighbour found
        # Every shortlisted image at once, (images, n, k): its nearest and second-nearest
        # descriptor among each query descriptor's neighbours.
        is_entry = owner[None, :, :] == shortlist[:, None, None]
        has1 = is_entry.any(axis=2)
        k1 = np.argmax(is_entry, axis=2)
        sel = np.arange(len(shortlist))[:, None]
        is_entry[sel, rows[None, :], k1] = False
        has2 = is_entry.any(axis=2)
        k2 = np.argmax(is_entry, axis=2)
        d1 = dist[rows[None, :], k1]
        # The second-nearest descriptor of this image; when it is beyond the k retrieved, the
        # k-th distance bounds it from below, which only loosens the test a little.
        d2 = np.where(has2, dist[rows[None, :], k2], farthest[None, :])
        good = has1 & (d1 < cfg.ratio * d2)
        nearest = idx[rows[None, :], k1]
        for i, entry in enumerate(shortlist):
            src = query.points_px[good[i]]
            dst = self._points[nearest[i][good[i]]]
            state = self._states[entry]
            inliers[state], homographies[state] = self._ransac(src, dst, cfg.ransac)
            verified[state] = True
        return self._scores(inliers, verified, state_votes, n, homographies)

    # -- the baseline: the paper's per-image method -------------------------------------------
    def build_image_indices(self) -> None:
        """Build the per-image FLANN indices of ``score_exhaustive`` now (else on first use):
        one trained matcher per bank image, as anyone running the paper's method on a fixed
        bank would keep them (matching against train descriptors given with each query would
        build a KD-tree per image per query)."""
        if self._image_matchers is not None:
            return
        matchers: list[cv2.DescriptorMatcher | None] = []
        for entry in self.bank.entries:
            if len(entry.features) < 2:
                matchers.append(None)
                continue
            m = cv2.FlannBasedMatcher(_flann_params(self._binary), {"checks": 32})
            m.add([entry.features.descriptors])
            m.train()
            matchers.append(m)
        self._image_matchers = matchers

    def score_exhaustive(self, query: Features) -> Scores:
        """Score ``query`` against every bank image with its own FLANN match, ratio test and
        RANSAC: the paper's method, each image's index built once (``build_image_indices``)."""
        inliers = np.zeros(self.bank.n_robots * self.bank.n_views, dtype=np.int64)
        verified = np.zeros_like(inliers, dtype=bool)
        homographies = np.full((inliers.size, 3, 3), np.nan)
        self.build_image_indices()
        assert self._image_matchers is not None
        for entry, state, image_matcher in zip(
            self.bank.entries, self._states, self._image_matchers, strict=True
        ):
            verified[state] = True
            train = entry.features
            if len(query) < 2 or image_matcher is None:
                continue
            matches = image_matcher.knnMatch(query.descriptors, k=2)
            good = [
                m[0]
                for m in matches
                if len(m) == 2 and m[0].distance < self.config.ratio * m[1].distance
            ]
            src = query.points_px[[g.queryIdx for g in good]]
            dst = train.points_px[[g.trainIdx for g in good]]
            inliers[state], homographies[state] = self._ransac(src, dst, "ransac")
        return self._scores(inliers, verified, np.zeros(inliers.shape), len(query), homographies)

    # -- shared ------------------------------------------------------------------------------
    def _ransac(self, src: np.ndarray, dst: np.ndarray, method: str) -> tuple[int, np.ndarray]:
        """RANSAC inliers of the query -> bank correspondences, and their homography (or NaN).

        method: a key of ``RANSAC_METHODS``.
        """
        none = np.full((3, 3), np.nan)
        if len(src) < MIN_MATCHES:
            return 0, none
        h, mask = cv2.findHomography(
            src.reshape(-1, 1, 2),
            dst.reshape(-1, 1, 2),
            RANSAC_METHODS[method],
            self.config.ransac_px,
        )
        if mask is None or h is None:
            return 0, none
        return int(mask.sum()), h

    def _scores(
        self,
        inliers: np.ndarray,
        verified: np.ndarray,
        votes: np.ndarray,
        n: int,
        homographies: np.ndarray,
    ) -> Scores:
        shape = (self.bank.n_robots, self.bank.n_views)
        return Scores(
            inliers.reshape(shape),
            verified.reshape(shape),
            votes.reshape(shape),
            n,
            homographies.reshape((*shape, 3, 3)),
        )
