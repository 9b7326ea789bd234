"""Features and scoring on rendered robots with known viewpoints."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tropha_cli.bank.features import DetectorConfig, FeatureExtractor, Features, to_gray8
from tropha_cli.bank.model import Bank, BankEntry, RobotInfo
from tropha_cli.bank.scoring import BankMatcher, MatchConfig, likelihood_from_similarity
from tropha_cli.bank.store import load_bank
from tropha_cli.sim.world.demo import DEMO_CAMERA, demo_robots
from tropha_cli.sim.world.render import render_view


def test_to_gray8_accepts_any_depth_and_channels() -> None:
    bgr = np.zeros((4, 5, 3), np.uint8)
    bgr[..., 2] = 255
    assert to_gray8(bgr).shape == (4, 5) and to_gray8(bgr)[0, 0] == 76  # BT.601 weight of red
    assert to_gray8(np.full((4, 5), 65535, np.uint16))[0, 0] == 255
    twelve_bit = np.array([[0, 2048, 4095]], np.uint16)  # a 12-bit camera in a 16-bit file
    assert to_gray8(twelve_bit).tolist() == [[0, 128, 255]]
    assert to_gray8(np.full((4, 5, 4), 10, np.uint8))[0, 0] == 10
    gray_alpha = np.stack([np.full((4, 5), 30, np.uint8), np.full((4, 5), 255, np.uint8)], axis=2)
    assert to_gray8(gray_alpha)[0, 0] == 30
    assert to_gray8(np.full((4, 5), 0.5))[0, 0] == 127
    with pytest.raises(ValueError, match="image"):
        to_gray8(np.zeros((2, 2, 2, 2)))
    with pytest.raises(ValueError, match="image"):
        to_gray8(np.zeros((2, 2, 5), np.uint8))


def test_rootsift_descriptors_have_unit_l2_norm() -> None:
    image, _ = render_view(demo_robots()[0], 45, DEMO_CAMERA)
    feats = FeatureExtractor(DetectorConfig()).extract(image)
    assert len(feats) > 50
    np.testing.assert_allclose(np.linalg.norm(feats.descriptors, axis=1), 1.0, atol=1e-3)
    orb = FeatureExtractor(DetectorConfig(name="orb")).extract(image)
    assert orb.descriptors.dtype == np.uint8 and orb.descriptors.shape[1] == 32


def _view_image(robot_index: int, angle: float, seed: int = 5) -> np.ndarray:
    image, _ = render_view(
        demo_robots()[robot_index],
        angle,
        DEMO_CAMERA,
        distance_m=1.1,
        seed=seed,
        blur_px=0.5,
        noise_sigma=2.0,
        background_seed=3,
    )
    return image


@pytest.mark.parametrize(
    ("robot", "angle", "view"), [(0, 90, 2), (1, 180, 4), (2, 250, 6), (3, 10, 0)]
)
def test_fast_and_exhaustive_scoring_find_the_true_state(
    demo_bank_file: Path, robot: int, angle: float, view: int
) -> None:
    bank = load_bank(demo_bank_file)
    matcher = BankMatcher(bank)
    feats = FeatureExtractor(bank.detector).extract(_view_image(robot, angle))
    fast = matcher.score(feats)
    full = matcher.score_exhaustive(feats)
    for scores in (fast, full):
        assert np.unravel_index(np.argmax(scores.similarity), scores.similarity.shape) == (
            robot,
            view,
        )
    assert fast.verified.sum() == matcher.config.shortlist
    assert full.verified.all()
    # The fast path verifies the best state with the same correspondences quality: similar inliers.
    assert fast.inliers[robot, view] >= 0.7 * full.inliers[robot, view]


def test_the_shortlist_verification_is_a_setting_and_the_paper_s_stays_classic(
    demo_bank_file: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bank = load_bank(demo_bank_file)
    usac = BankMatcher(bank)
    assert usac.config.ransac == "usac_fast"
    classic = usac.configured(MatchConfig(ransac="ransac"))
    assert classic._index is usac._index  # one FLANN index for both
    assert usac.configured(MatchConfig()) is usac
    feats = FeatureExtractor(bank.detector).extract(_view_image(2, 250))
    fast_usac, fast_classic = usac.score(feats), classic.score(feats)
    assert np.array_equal(fast_usac.verified, fast_classic.verified)  # the same shortlist
    # verified otherwise: the same inliers on this clean view, other homographies
    assert np.array_equal(fast_usac.inliers > 0, fast_classic.inliers > 0)
    assert not np.allclose(fast_usac.homographies, fast_classic.homographies, equal_nan=True)
    # The paper's method verifies every image with classic RANSAC, whatever the setting.
    methods = []
    find = cv2.findHomography

    def spy(src, dst, method, *args):
        methods.append(method)
        return find(src, dst, method, *args)

    monkeypatch.setattr(cv2, "findHomography", spy)
    usac.score_exhaustive(feats)
    assert methods and set(methods) == {cv2.RANSAC}
    methods.clear()
    usac.score(feats)
    assert methods and set(methods) == {cv2.USAC_FAST}
    with pytest.raises(ValueError, match="unknown RANSAC method 'lmeds'"):
        MatchConfig(ransac="lmeds")


def test_twins_are_ambiguous_from_their_shared_side(demo_bank_file: Path) -> None:
    bank = load_bank(demo_bank_file)
    feats = FeatureExtractor(bank.detector).extract(_view_image(0, 0))
    sim = BankMatcher(bank).score(feats).similarity
    r1, r2 = sim[0, 0], sim[1, 0]
    assert min(r1, r2) > 0.5 * max(r1, r2), "R1 and R2 look alike from the right side"
    lik = likelihood_from_similarity(sim)
    assert lik.min() >= 1.0, "the floor keeps every state alive"


def test_query_of_another_size_and_depth_is_handled(demo_bank_file: Path) -> None:
    bank = load_bank(demo_bank_file)
    image = _view_image(3, 135)
    big16 = (
        cv2.resize(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), None, fx=2, fy=2).astype(np.uint16)
        * 257
    )
    scores = BankMatcher(bank).score(FeatureExtractor(bank.detector).extract(big16))
    assert np.unravel_index(np.argmax(scores.similarity), scores.similarity.shape) == (3, 3)
    # A 12-bit camera image in a 16-bit file scores as well as the 8-bit one (with the top
    # 8 of 16 bits it kept a quarter of the features and inliers).
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    matcher, extractor = BankMatcher(bank), FeatureExtractor(bank.detector)
    eight = matcher.score(extractor.extract(gray))
    twelve = matcher.score(extractor.extract(gray.astype(np.uint16) * 16))
    assert np.unravel_index(np.argmax(twelve.similarity), twelve.similarity.shape) == (3, 3)
    assert twelve.inliers[3, 3] >= 0.8 * eight.inliers[3, 3]


def test_featureless_query_scores_nothing(demo_bank_file: Path) -> None:
    bank = load_bank(demo_bank_file)
    scores = BankMatcher(bank).score(
        FeatureExtractor(bank.detector).extract(np.full((240, 320), 128, np.uint8))
    )
    assert scores.n_features == 0 and scores.inliers.sum() == 0


class _SparseLshIndex:
    """An LSH index that found only the nearest neighbour: the rest come back as index -1."""

    def __init__(self, nearest: np.ndarray) -> None:
        self.nearest = nearest

    def knnSearch(self, descriptors: np.ndarray, k: int, params: dict) -> tuple:
        idx = np.full((len(descriptors), k), -1, np.int32)
        dist = np.full((len(descriptors), k), np.iinfo(np.int32).max, np.int32)
        idx[:, 0], dist[:, 0] = self.nearest, 10
        return idx, dist


def test_neighbours_lsh_did_not_find_vote_for_no_bank_image() -> None:
    rng = np.random.default_rng(1)

    def feats(n: int) -> Features:
        points = rng.random((n, 2), dtype=np.float32) * 100
        return Features(points, rng.integers(0, 256, (n, 32), dtype=np.uint8))

    entries = [BankEntry(0, 0, feats(6), "first"), BankEntry(0, 1, feats(6), "last")]
    bank = Bank(DetectorConfig(name="orb"), [RobotInfo("A")], [0.0, 180.0], entries)
    matcher = BankMatcher(bank)
    matcher._index = _SparseLshIndex(nearest=np.arange(6))  # every query feature -> entry 0
    scores = matcher.score(feats(6))
    assert scores.votes[0, 0] == pytest.approx(6.0)
    assert scores.votes[0, 1] == 0.0, "index -1 must not count for the last bank image"
    # With no second neighbour found, the ratio test has nothing to pass against: no inliers.
    assert scores.inliers.sum() == 0
