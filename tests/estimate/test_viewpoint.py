"""The continuous viewpoint: exact on a Gaussian score profile, the homography cue, fused over moves."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tropha_cli.estimate.tracking import accepts, track
from tropha_cli.estimate.viewpoint import (
    ViewCues,
    ViewOffsets,
    ViewpointFuser,
    continuous_view_deg,
    homography_offset_deg,
    score_offsets_deg,
    state_offsets,
)

ANGLES = [45.0 * i for i in range(8)]
SPREAD = 16.0


def _profile(true_deg: float, spread_deg: float = SPREAD) -> np.ndarray:
    """A likelihood that falls off as a Gaussian of the angle to each bank view."""
    diff = (np.array(ANGLES) - true_deg + 180.0) % 360.0 - 180.0
    return np.exp(-0.5 * (diff / spread_deg) ** 2)


@pytest.mark.parametrize("true_deg", [100.0, 112.0, 80.0, 3.0, 350.0])
def test_a_gaussian_score_profile_gives_the_true_angle(true_deg: float) -> None:
    assert continuous_view_deg(_profile(true_deg), ANGLES, spread_deg=SPREAD) == pytest.approx(
        true_deg, abs=1e-6
    )


def test_a_posterior_of_three_images_needs_its_update_count() -> None:
    posterior = _profile(100.0) ** 3
    posterior /= posterior.sum()
    assert continuous_view_deg(posterior, ANGLES, updates=3) == pytest.approx(100.0, abs=1e-6)
    # Read as one image, the sharper profile looks nearer to the bank view (90).
    assert continuous_view_deg(posterior, ANGLES, updates=1) < 95.0


def test_the_offset_stays_within_half_the_spacing() -> None:
    lik = np.array([1.0, 100.0, 1.0, 1.0])  # no neighbour has any evidence
    assert score_offsets_deg(lik, 45.0)[1] == pytest.approx(0.0)
    lik = np.array([1.0, 10.0, 10.0, 1.0])  # two equal views: the midpoint between them
    assert score_offsets_deg(lik, 45.0)[1] == pytest.approx(22.5)
    assert score_offsets_deg(lik, 45.0)[2] == pytest.approx(-22.5)
    with pytest.raises(ValueError, match="one weight per bank view"):
        continuous_view_deg(np.ones(3), ANGLES)


def test_homography_offset_from_the_shift_of_the_bank_centre() -> None:
    # The query sees the bank centre (60, 50) 8 px to the right: the homography (query -> bank)
    # translates by -8 px. With a half width of 40 px that is 0.2 half widths: 25 degrees at
    # 0.008 per degree, clockwise (the centre moves left for a counter-clockwise viewpoint).
    h = np.array([[1.0, 0.0, -8.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    assert homography_offset_deg(h, (60.0, 50.0), 40.0, shift_per_deg=0.008) == pytest.approx(-25.0)
    assert homography_offset_deg(np.full((3, 3), np.nan), (60.0, 50.0), 40.0) is None
    assert homography_offset_deg(np.zeros((3, 3)), (60.0, 50.0), 40.0) is None


def test_state_offsets_mix_the_two_cues_and_clip() -> None:
    lik = np.tile(_profile(100.0), (2, 1))
    inliers = np.full((2, 8), 20)
    homographies = np.full((2, 8, 3, 3), np.nan)
    homographies[0, 2] = np.array([[1.0, 0.0, 4.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    extents = np.tile([60.0, 50.0, 50.0], (2, 8, 1))
    cues = ViewCues(shift_per_deg=0.008, half_inliers=20.0)  # 20 inliers: the cues weigh alike
    offs = state_offsets(lik, inliers, homographies, extents, 45.0, cues=cues)
    # Robot 1 has no homography: the score cue alone, 10 degrees past view 2 (90).
    assert offs.offset_deg[1, 2] == pytest.approx(10.0)
    # Robot 0: homography cue 4/50/0.008 = 10 degrees, score cue 10: the mix is 10.
    assert offs.offset_deg[0, 2] == pytest.approx(10.0)
    homographies[0, 2, 0, 2] = 40.0  # 100 degrees: clipped with the score cue to +22.5
    offs = state_offsets(lik, inliers, homographies, extents, 45.0, cues=cues)
    assert offs.offset_deg[0, 2] == pytest.approx(22.5)
    np.testing.assert_array_equal(offs.weight, lik)


def test_the_homography_weighs_more_the_more_inliers_it_has() -> None:
    lik = np.tile(_profile(100.0), (1, 1))  # the score cue: 10 deg past view 2
    homographies = np.full((1, 8, 3, 3), np.nan)
    homographies[0, 2] = np.array([[1.0, 0.0, -2.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    extents = np.tile([60.0, 50.0, 50.0], (1, 8, 1))  # homography cue: -2/50/0.008 = -5 deg
    cues = ViewCues(shift_per_deg=0.008, half_inliers=10.0)
    few, many = (
        state_offsets(lik, np.full((1, 8), n), homographies, extents, 45.0, cues=cues)
        for n in (5, 90)
    )
    assert few.offset_deg[0, 2] == pytest.approx(10.0 - 15.0 * 5 / 15)  # weight 1/3
    assert many.offset_deg[0, 2] == pytest.approx(10.0 - 15.0 * 90 / 100)  # weight 0.9
    fixed = replace(cues, half_inliers=None, fixed_weight=0.6)  # the older logs' rule
    assert fixed.homography_weight(5) == fixed.homography_weight(90) == 0.6
    assert cues.homography_weight(0) == 0.0


def test_the_fuser_carries_offsets_along_the_moves() -> None:
    fuser = ViewpointFuser(ANGLES)
    first = np.zeros((1, 8))
    first[0, 2] = 8.0  # first image: 8 degrees past view 2 (90)
    fuser.add(ViewOffsets(first, np.full((1, 8), 1.0)))
    fuser.move(1)
    second = np.zeros((1, 8))
    second[0, 3] = 14.0  # the next image, one view on: 14 degrees past view 3 (135)
    fuser.add(ViewOffsets(second, np.full((1, 8), 3.0)))
    assert fuser.offset_deg(0, 3) == pytest.approx((8.0 * 1 + 14.0 * 3) / 4)
    assert fuser.view_deg(0, 3) == pytest.approx(135.0 + 12.5)
    assert ViewpointFuser(ANGLES).view_deg(0, 5) == 225.0  # no image: the bank view


def test_tracking_carries_the_continuous_viewpoint() -> None:
    liks = [np.tile(_profile(100.0 + 45.0 * k), (2, 1)) for k in range(3)]
    liks = [lik * np.array([[1.0], [0.5]]) for lik in liks]  # robot 0 is the likelier one
    trace = track(liks, 1, threshold=1e9, angles_deg=ANGLES)
    # No offsets given: the posterior's score profile, read with its update count.
    assert [round(s.view_deg, 6) for s in trace] == [100.0, 145.0, 190.0]
    offsets = [ViewOffsets(np.full((2, 8), 5.0), lik) for lik in liks]
    # The best state's own fused viewpoint: every image says 5 deg past each bank view, the
    # camera is 10 deg past (100, 145, 190).
    trace = track(liks, 1, threshold=1e9, offsets=offsets, angles_deg=ANGLES, side_mean=False)
    assert [s.view for s in trace] == [2, 3, 4]
    assert [s.view_deg for s in trace] == pytest.approx([95.0, 140.0, 185.0])
    # Over the side, from the second image on: the next view (5 past it is 40 deg on) holds
    # more of the posterior than the one before, so the estimate moves towards the camera.
    side = track(liks, 1, threshold=1e9, offsets=offsets, angles_deg=ANGLES)
    assert side[0].view_deg == pytest.approx(95.0)
    assert 140.1 < side[1].view_deg < 145.0 and 185.01 < side[2].view_deg < 190.0


def _between_views_1_and_2(images: int) -> ViewpointFuser:
    """Images of a camera at 70 deg: state (0, 1) reads them as past the midpoint (its offset
    clipped at +22.5), state (0, 2) as 15 deg short of view 2 (90)."""
    fuser = ViewpointFuser(ANGLES)
    offsets = np.zeros((1, 8))
    offsets[0, 1], offsets[0, 2] = 22.5, -15.0
    for _ in range(images):
        fuser.add(ViewOffsets(offsets, np.ones((1, 8))))
    return fuser


def test_the_side_mean_can_cross_the_midpoint_the_best_state_cannot() -> None:
    fuser = _between_views_1_and_2(images=2)
    posterior = np.zeros((1, 8))
    posterior[0, 1], posterior[0, 2] = 0.55, 0.45  # the filter's best: view 1 (45 deg)
    assert fuser.view_deg(0, 1) == pytest.approx(67.5)
    # By hand: 67.5 + atan2(0.45 sin 7.5, 0.55 + 0.45 cos 7.5) = 67.5 + 3.375 deg.
    assert fuser.fused_view_deg(posterior, 0, 1) == pytest.approx(70.875, abs=0.01)
    # The far neighbour (view 0) has no weight; a view outside the side is never read.
    posterior[0, 4] = 10.0
    assert fuser.fused_view_deg(posterior, 0, 1) == pytest.approx(70.875, abs=0.01)
    # Older logs, and a side without weight (none, or NaN): the state's own viewpoint.
    assert fuser.fused_view_deg(posterior, 0, 1, side_mean=False) == pytest.approx(67.5)
    assert fuser.fused_view_deg(np.zeros((1, 8)), 0, 1) == pytest.approx(67.5)
    assert fuser.fused_view_deg(np.full((1, 8), np.nan), 0, 1) == pytest.approx(67.5)


def test_the_side_mean_of_one_image_is_its_state() -> None:
    fuser = _between_views_1_and_2(images=1)
    posterior = np.zeros((1, 8))
    posterior[0, 1], posterior[0, 2] = 0.55, 0.45
    assert fuser.fused_view_deg(posterior, 0, 1) == pytest.approx(67.5)
    assert fuser.fused_view_deg(np.zeros((1, 8)), 0, 1) == pytest.approx(67.5)  # no weight


def test_the_spread_is_how_far_the_images_disagree_in_the_state() -> None:
    fuser = ViewpointFuser(ANGLES)
    first = np.zeros((1, 8))
    first[0, 2] = 8.0
    fuser.add(ViewOffsets(first, np.full((1, 8), 1.0)))
    assert np.isnan(fuser.spread_deg(0, 2))  # one image cannot disagree with itself
    fuser.move(1)
    second = np.zeros((1, 8))
    second[0, 3] = 16.0  # one view on, the state (0, 3) is where (0, 2) was
    fuser.add(ViewOffsets(second, np.full((1, 8), 3.0)))
    # Mean (8 * 1 + 16 * 3) / 4 = 14; spread sqrt((1 * 6^2 + 3 * 2^2) / 4) = sqrt(12).
    assert fuser.offset_deg(0, 3) == pytest.approx(14.0)
    assert fuser.spread_deg(0, 3) == pytest.approx(np.sqrt(12.0))
    # Another state pairs other entries: (0, 4) reads first[0, 3] = 0 and second[0, 4] = 0.
    assert fuser.spread_deg(0, 4) == pytest.approx(0.0)


def test_an_image_that_barely_matched_the_state_does_not_confirm_it() -> None:
    """Weights 1 (the likelihood's floor: no inlier) and 61: one image's worth, no spread."""
    fuser = ViewpointFuser(ANGLES)
    fuser.add(ViewOffsets(np.full((1, 8), -20.0), np.full((1, 8), 1.0)))
    fuser.move(1)
    fuser.add(ViewOffsets(np.full((1, 8), 10.0), np.full((1, 8), 61.0)))
    assert np.isnan(fuser.spread_deg(0, 3))  # effective count 62^2 / (1 + 61^2) = 1.03
    assert fuser.offset_deg(0, 3) == pytest.approx((-20.0 + 610.0) / 62)


def test_a_track_is_settled_when_its_images_agree() -> None:
    liks = [
        np.tile(_profile(100.0 + 45.0 * k), (2, 1)) * np.array([[1.0], [0.5]]) for k in range(3)
    ]
    agreeing = [ViewOffsets(np.full((2, 8), 5.0), lik) for lik in liks]
    trace = track(liks, 1, threshold=1e9, offsets=agreeing, angles_deg=ANGLES)
    assert np.isnan(trace[0].view_spread_deg) and not trace[0].view_settled
    assert [s.view_spread_deg for s in trace[1:]] == pytest.approx([0.0, 0.0])
    assert all(s.view_settled for s in trace[1:])
    # Images that put the camera 20 degrees either side of the same view do not settle it.
    swinging = [ViewOffsets(np.full((2, 8), 20.0 * (-1) ** k), lik) for k, lik in enumerate(liks)]
    trace = track(liks, 1, threshold=1e9, offsets=swinging, angles_deg=ANGLES)
    assert trace[1].view_spread_deg == pytest.approx(20.0)
    assert not any(s.view_settled for s in trace)
    # Without offsets there is nothing to compare.
    assert all(
        np.isnan(s.view_spread_deg) for s in track(liks, 1, threshold=1e9, angles_deg=ANGLES)
    )


def test_a_confident_estimate_waits_for_its_viewpoint_to_settle() -> None:
    nan = float("nan")
    assert accepts(True, False, 4.0, last_view=False)
    assert not accepts(True, False, 14.0, last_view=False)  # the images disagree: look again
    assert not accepts(True, True, nan, last_view=False)  # one image's worth: look again
    assert accepts(True, True, 14.0, last_view=True)  # no view left to settle it
    assert accepts(False, True, 14.0, last_view=True)  # the type was decided earlier
    assert not accepts(False, False, 4.0, last_view=True)  # never confident: not accepted
    assert not accepts(False, True, 4.0, last_view=False)
    assert accepts(True, False, 9.0, last_view=False, settled_deg=10.0)
    assert not accepts(True, False, 9.0, last_view=False, settled_deg=8.0)


def test_tracking_orbits_on_until_the_images_agree_on_the_viewpoint() -> None:
    liks = [np.tile(_profile(90.0 + 45.0 * k), (2, 1)) * np.array([[1.0], [0.2]]) for k in range(4)]
    offs = [
        ViewOffsets(np.full((2, 8), d), lik) for d, lik in zip((-10, 14, 2, 2), liks, strict=True)
    ]
    # Equal weights. The type is clear at the second image, the viewpoint is not (spread 12 deg);
    # the third image settles it (offsets -12, +12, 0 about their mean: sqrt(288 / 3) = 9.8 deg).
    trace = track(liks, 1, threshold=1.8, offsets=offs, angles_deg=ANGLES)
    assert [s.accepted for s in trace] == [False, False, True]
    assert trace[1].degree_of_belief >= 1.8 and trace[1].view_spread_deg == pytest.approx(12.0)
    assert trace[2].view_spread_deg == pytest.approx(np.sqrt(96.0)) and trace[2].view_settled
    # On the degree of belief alone, the paper's rule: accepted at the second image.
    paper = track(liks, 1, threshold=1.8, offsets=offs, angles_deg=ANGLES, settle_views=False)
    assert [s.step for s in paper] == [1, 2] and paper[-1].accepted
    # Images that never agree: accepted at the last one, as the turn ends.
    swinging = [ViewOffsets(np.full((2, 8), 20.0 * (-1) ** k), lik) for k, lik in enumerate(liks)]
    trace = track(liks, 1, threshold=1.8, offsets=swinging, angles_deg=ANGLES)
    assert [s.accepted for s in trace] == [False, False, False, True]
    assert not trace[-1].view_settled
