"""What the docking procedure sees in one image: the receiver (bank match) or the marker.

Pure: an image, the bank matcher and the camera in; a sighting out. The same functions run in
the simulated world, on replay and live, so a replay of a logged image sees what the run saw.
The receiver's place comes from the bank match itself (docs/design.md, "Orbit"): the matched
bank view was taken from a known distance with a known focal length, so the homography's scale
gives the range, and where it puts the bank image's centre (the robot's aim point) gives the
bearing.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from tropha_cli.bank.features import to_gray8
from tropha_cli.bank.scoring import BankMatcher, Scores, likelihood_from_similarity
from tropha_cli.dock.procedure.receivers import ReceiverType, Transmitter
from tropha_cli.estimate.viewpoint import DEFAULT_VIEW_CUES, ViewCues
from tropha_cli.vision.marker import MarkerPose, estimate_marker_pose, parse_marker_spec

# A homography whose scale is outside this range is a bad match, not a receiver 100x nearer.
MIN_SCALE, MAX_SCALE = 0.1, 10.0
# Images wider than this are halved (area interpolation) before the bank match: feature
# extraction costs grow with the pixels, the bank's views are 320 px wide, and a receiver 0.5-1.5
# m away still fills enough of a 320-px image (on the simulated world: success and recognition
# as at full size, about 3x faster). The marker is found at full resolution.
MATCH_MAX_WIDTH_PX = 400


@dataclass(frozen=True)
class ReceiverSighting:
    """The bank match of one image and where it puts the receiver.

    likelihood: (n_robots, n_views) for the grid filter. inliers: (n_robots, n_views) RANSAC
    inliers. centre_xy_m: the receiver's centre in the current robot frame (None when the best
    match has no usable homography).
    """

    likelihood: np.ndarray
    inliers: np.ndarray
    n_features: int
    centre_xy_m: tuple[float, float] | None
    # (n_robots, n_views): where between the bank views the camera stands, degrees from each
    # state's bank view (``tropha_cli.estimate.viewpoint``: the score profile and the homography).
    view_offset_deg: np.ndarray | None = None

    @property
    def best(self) -> tuple[int, int]:
        """(robot, view) with the most inliers in this image alone."""
        flat = int(np.argmax(self.inliers))
        r, v = divmod(flat, self.inliers.shape[1])
        return r, v

    @property
    def best_inliers(self) -> int:
        """The inlier count of the best state of this image."""
        return int(self.inliers.max()) if self.inliers.size else 0


def sight_receiver(
    image: np.ndarray,
    matcher: BankMatcher,
    receivers: list[ReceiverType],
    transmitter: Transmitter,
    *,
    cues: ViewCues = DEFAULT_VIEW_CUES,
) -> ReceiverSighting:
    """Score ``image`` against the bank and locate the best match's receiver.

    cues: how the viewpoint offsets are read from the scores (a log's settings keep them).
    """
    scores, factor = score_at_match_size(image, matcher)
    return sighting_from_scores(scores, matcher, receivers, transmitter, factor, cues=cues)


def score_at_match_size(image: np.ndarray, matcher: BankMatcher) -> tuple[Scores, float]:
    """The bank scores of ``image`` halved until at most ``MATCH_MAX_WIDTH_PX`` wide, and the
    factor it was scored at (0.5: half size). Every path that matches a camera image against the
    bank (the procedure, a foreign bag's replay) scores it so."""
    # Grey first, as the log keeps it: a replay of the logged grey image must see these pixels.
    gray = to_gray8(image)
    factor = 1.0
    while gray.shape[1] * factor > MATCH_MAX_WIDTH_PX:
        factor /= 2
    small = gray
    if factor < 1.0:
        size = (round(gray.shape[1] * factor), round(gray.shape[0] * factor))
        small = cv2.resize(gray, size, interpolation=cv2.INTER_AREA)
    return matcher.score_image(small), factor


def sighting_from_scores(
    scores: Scores,
    matcher: BankMatcher,
    receivers: list[ReceiverType],
    transmitter: Transmitter,
    factor: float = 1.0,
    *,
    cues: ViewCues = DEFAULT_VIEW_CUES,
) -> ReceiverSighting:
    """The sighting of one image from its bank scores (see ``sight_receiver``).

    factor: the scale of the scored image against the camera's (0.5: scored at half size).
    """
    likelihood = likelihood_from_similarity(scores.similarity)
    inliers = np.asarray(scores.inliers)
    offsets = matcher.view_offsets(scores, likelihood, cues=cues).offset_deg
    centre = None
    if inliers.size and inliers.max() > 0:
        r, v = divmod(int(np.argmax(inliers)), inliers.shape[1])
        centre = _receiver_centre(
            scores.homographies[r, v], matcher.bank.image_size, receivers[r], transmitter, factor
        )
    return ReceiverSighting(likelihood, inliers, scores.n_features, centre, offsets)


def _receiver_centre(
    query_to_bank: np.ndarray,
    bank_size: tuple[int, int],
    receiver: ReceiverType,
    transmitter: Transmitter,
    factor: float = 1.0,
) -> tuple[float, float] | None:
    """The receiver centre in the robot frame from the best match's homography, or None."""
    if not np.all(np.isfinite(query_to_bank)):
        return None
    try:
        bank_to_query = np.linalg.inv(query_to_bank)
    except np.linalg.LinAlgError:
        return None
    w, h = bank_size
    centre_bank = np.array([w / 2.0, h / 2.0, 1.0])
    q = bank_to_query @ centre_bank
    if abs(q[2]) < 1e-12:
        return None
    centre_scored = q[:2] / q[2]
    # Bank pixels per camera pixel (the scored image's pixels are 1 / factor camera pixels).
    scale = _scale(query_to_bank, centre_scored) * factor
    centre_query = centre_scored / factor
    if not MIN_SCALE <= scale <= MAX_SCALE:
        return None
    camera = transmitter.camera
    focal_q = float(camera.camera_matrix[0, 0])
    # Image size is focal / range: range_q = range_bank * (bank px per query px) * f_q / f_bank.
    range_m = receiver.view_distance_m * scale * focal_q / receiver.view_focal_px
    ray = cv2.undistortPoints(
        centre_query.reshape(1, 1, 2), camera.camera_matrix, camera.dist_coeffs
    ).reshape(2)
    direction_cam = np.array([ray[0], ray[1], 1.0])
    direction_cam /= np.linalg.norm(direction_cam)
    robot_T_camera = transmitter.mount.robot_T_camera()
    direction = robot_T_camera[:3, :3] @ direction_cam
    point = robot_T_camera[:3, 3] + range_m * direction
    return float(point[0]), float(point[1])


def _scale(h: np.ndarray, at: np.ndarray) -> float:
    """The local linear scale of homography ``h`` at pixel ``at``: sqrt(|det Jacobian|)."""
    x, y = float(at[0]), float(at[1])
    p = h @ np.array([x, y, 1.0])
    w = p[2]
    jac = (h[:2, :2] * w - np.outer(p[:2], h[2, :2])) / (w * w)
    return math.sqrt(abs(float(np.linalg.det(jac))))


def sight_marker(
    gray: np.ndarray, receiver: ReceiverType, timeout_ms: float, clock: Callable[[], float]
) -> MarkerPose:
    """The receiver's marker in ``gray``, with the camera of its dock reference; ``clock``: what
    the detection's time budget is measured on."""
    ref = receiver.dock
    spec = parse_marker_spec(ref.marker)
    return estimate_marker_pose(gray, spec, ref.camera, timeout_ms=timeout_ms, clock=clock)
