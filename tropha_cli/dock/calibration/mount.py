"""Hand-eye calibration of the camera mount from planar base motions seen on the marker.

Each observation is the marker seen before and after one base motion (``camera_T_marker``
twice) and that motion as the odometry reports it (a relative :class:`Pose2D`). With
A = r0_T_r1 (the base motion), B = c0_T_c1 (the camera motion) and X = robot_T_camera,
A X = X B.

OpenCV's ``calibrateHandEye`` solves this for general motions; with a base that only turns
about the floor normal and drives on the floor every rotation axis is the same, and its
solvers are then degenerate (the component of X along that axis is unobservable, and
Tsai-Lenz needs two non-parallel axes). The planar case is solved directly instead:

1. The rotation axis of every camera motion is the floor normal in the camera frame: it gives
   the mount's pitch and roll (the turns' rotation vectors, signed by the commanded turn).
2. The mount's yaw and x, y come from the translation part, (R_A - I) t_X = R_X t_B - t_A,
   which is linear in (x, y, cos yaw, sin yaw) once pitch and roll are known. The turn angle
   in R_A is the camera's own (A and B are conjugate rotations, so their angles are equal),
   and the drives' length is scaled by an unknown odometry factor: the system is homogeneous
   in (x, y, cos yaw, sin yaw, distance scale) and its null vector, scaled to a unit
   (cos, sin), is the answer. So neither odometry scale error biases the mount.
3. The mount's height z is not observable from planar motion (moving the camera up the floor
   normal changes nothing the motions show): it is kept from the given mount.

Pure computation: no devices. :func:`observe_motions` drives a base and takes the pictures.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount, camera_motion
from tropha_cli.geometry.mount_file import mount_to_table
from tropha_cli.geometry.transforms import (
    R_BODY_OPTICAL,
    Pose2D,
    compose,
    invert,
    matrix_to_rpy,
    rpy_to_matrix,
)

# A turn smaller than this (camera-measured) carries no usable axis: its rotation vector is noise.
MIN_TURN_RAD = math.radians(3.0)
# A drive shorter than this gives no usable direction for the yaw.
MIN_DRIVE_M = 0.05

CALIBRATION_HINT = (
    "make at least two turns in place (e.g. +-15 deg) and one straight drive (e.g. +-0.1 m) "
    "with the marker in view before and after each"
)


@dataclass(frozen=True)
class MotionObservation:
    """One base motion: the marker before and after it, and the odometry's account of it.

    before, after: (4, 4) camera_T_marker. odometry: the motion r0_T_r1 the odometry reports
    (a turn in place: theta only; a straight drive: x only). kind: "turn" or "drive";
    commanded: the turn (rad, unwrapped: a full turn is 2 pi, which the odometry's wrapped
    heading shows as 0) or drive (m) the base was asked for.
    """

    before: np.ndarray
    after: np.ndarray
    odometry: Pose2D
    kind: str = "turn"
    commanded: float = 0.0

    @property
    def camera_motion(self) -> np.ndarray:
        """B = c0_T_c1 = c0_T_m inv(c1_T_m)."""
        return camera_motion(self.before, self.after)

    @property
    def is_turn(self) -> bool:
        """Whether this motion is a turn in place."""
        return self.kind == "turn"


@dataclass(frozen=True)
class MountCalibration:
    """The calibrated mount and how well it explains the observations.

    rotation_residuals_deg / translation_residuals_mm: per observation, |A X - X B| with the
    corrected base motion. turn_scale / distance_scale: what the camera measured over what the
    odometry said (by-products; 1.0 = exact odometry).
    """

    mount: CameraMount
    rotation_residuals_deg: tuple[float, ...]
    translation_residuals_mm: tuple[float, ...]
    turn_scale: float
    distance_scale: float
    observations: int

    def to_json(self) -> dict[str, Any]:
        return {
            "mount": mount_to_table(self.mount),
            "z_observable": False,
            "observations": self.observations,
            "rotation_residual_deg_max": max(self.rotation_residuals_deg, default=0.0),
            "translation_residual_mm_max": max(self.translation_residuals_mm, default=0.0),
            "turn_scale": self.turn_scale,
            "distance_scale": self.distance_scale,
        }


def _rotation_vector(rotation: np.ndarray) -> np.ndarray:
    vec, _ = cv2.Rodrigues(np.asarray(rotation, dtype=np.float64))
    return vec.reshape(3)


def _rz(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def floor_normal(observations: Sequence[MotionObservation]) -> np.ndarray:
    """The floor normal (robot +z) in the camera frame, from the turns' rotation axes."""
    total = np.zeros(3)
    for obs in observations:
        if not obs.is_turn or abs(obs.commanded) > math.pi:
            continue  # a full turn comes back to (nearly) no rotation: no axis
        omega = _rotation_vector(obs.camera_motion[:3, :3])
        if np.linalg.norm(omega) < MIN_TURN_RAD:
            continue
        # Sum the signed rotation vectors: larger turns weigh more, as their axis is surer.
        total += math.copysign(1.0, obs.odometry.theta_rad) * omega
    norm = float(np.linalg.norm(total))
    if norm == 0.0:
        raise DataError(
            "mount calibration: no turn was seen on the marker (the floor normal is unknown)",
            hint=CALIBRATION_HINT,
        )
    return total / norm


def tilt_from_normal(normal_camera: np.ndarray) -> tuple[float, float]:
    """(roll, pitch) of a mount whose optical frame sees the robot's +z as ``normal_camera``."""
    # robot_T_camera = R_body R_BO and R_body = Rz Ry Rx, so R_body^T e_z = R_BO n, which does
    # not depend on the yaw: Rx(-roll) Ry(-pitch) e_z = (-sin p, sin r cos p, cos r cos p).
    n = R_BODY_OPTICAL @ np.asarray(normal_camera, dtype=np.float64)
    pitch = math.atan2(-n[0], math.hypot(n[1], n[2]))
    roll = math.atan2(n[1], n[2])
    return roll, pitch


# An observation is an outlier (a marker pose flipped or misread) when its residual exceeds
# this many times the median, and at least OUTLIER_MIN_MM.
OUTLIER_FACTOR = 4.0
OUTLIER_MIN_MM = 10.0


def calibrate_mount(
    observations: Sequence[MotionObservation], z_m: float = 0.0
) -> MountCalibration:
    """The mount X = robot_T_camera solving A_i X = X B_i for planar base motions.

    z_m: the mount's height, kept as given (planar motion does not observe it). A motion
    whose residual is far above the others' (a marker pose that flipped, one bad picture
    spoils the motions into and out of it) is dropped and the mount solved again;
    ``observations`` of the result counts those used. DataError when the motions cannot
    determine the mount (no turn, or no two independent translation constraints).
    """
    obs = list(observations)
    for _ in range(3):
        first = _solve(obs, z_m)
        limit = max(
            OUTLIER_FACTOR * float(np.median(first.translation_residuals_mm)), OUTLIER_MIN_MM
        )
        kept = [o for o, r in zip(obs, first.translation_residuals_mm, strict=True) if r <= limit]
        if len(kept) == len(obs):
            return first
        obs = kept
    return _solve(obs, z_m)


def _solve(obs: list[MotionObservation], z_m: float) -> MountCalibration:
    """One least-squares solution over all of ``obs``."""
    normal = floor_normal(obs)
    roll, pitch = tilt_from_normal(normal)
    r_tilt = rpy_to_matrix(roll, pitch, 0.0) @ R_BODY_OPTICAL

    rows: list[np.ndarray] = []
    turn_ratios: list[tuple[float, float]] = []
    has_drive = False
    for o in obs:
        if o.is_turn and abs(o.commanded) > math.pi:
            continue  # full turns are for the odometry calibration
        b = o.camera_motion
        theta = float(_rotation_vector(b[:3, :3]) @ normal)  # signed, about the floor normal
        r_a = _rz(theta)[:2, :2] - np.eye(2)
        v = (r_tilt @ b[:3, 3])[:2]
        t_odo = np.array([o.odometry.x_m, o.odometry.y_m])
        if o.is_turn:
            turn_ratios.append((theta, o.odometry.theta_rad))
        else:
            has_drive = has_drive or float(np.linalg.norm(t_odo)) >= MIN_DRIVE_M
        # (R_A - I) t - Rz(yaw) v + s t_odo = 0, unknowns u = (tx, ty, c, s, scale):
        # Rz(yaw) v = [c vx - s vy, s vx + c vy].
        for k in range(2):
            rot_part = [-v[0], v[1]] if k == 0 else [-v[1], -v[0]]
            rows.append(np.array([r_a[k, 0], r_a[k, 1], rot_part[0], rot_part[1], t_odo[k]]))
    if not has_drive:
        raise DataError(
            "mount calibration: no straight drive was seen on the marker (the yaw is unknown)",
            hint=CALIBRATION_HINT,
        )
    m = np.vstack(rows)
    _, sv, vt = np.linalg.svd(m)
    u = vt[-1]
    cs = math.hypot(u[2], u[3])
    if cs == 0.0 or sv[-2] < 1e-9:
        raise DataError(
            "mount calibration: the motions do not determine the mount (degenerate system)",
            hint=CALIBRATION_HINT,
        )
    u = u / cs
    if u[4] < 0:  # the sign that makes the distance scale positive
        u = -u
    tx, ty, c, s, distance_scale = (float(x) for x in u)
    yaw = math.atan2(s, c)
    mount = CameraMount(tx, ty, z_m, *_rpy_of(_rz(yaw) @ r_tilt @ R_BODY_OPTICAL.T))
    turn_scale = _ratio(turn_ratios)
    rot_res, trans_res = residuals(obs, mount, turn_scale, distance_scale)
    return MountCalibration(mount, rot_res, trans_res, turn_scale, distance_scale, len(obs))


def _rpy_of(rotation: np.ndarray) -> tuple[float, float, float]:
    roll, pitch, yaw = matrix_to_rpy(rotation)
    return float(roll), float(pitch), float(yaw)


def _ratio(pairs: Sequence[tuple[float, float]]) -> float:
    """Least-squares factor k in measured = k * commanded (1.0 without data)."""
    den = sum(c * c for _, c in pairs)
    if den == 0.0:
        return 1.0
    return sum(m * c for m, c in pairs) / den


def residuals(
    observations: Sequence[MotionObservation],
    mount: CameraMount,
    turn_scale: float = 1.0,
    distance_scale: float = 1.0,
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Per observation |A X - X B|: rotation (deg) and translation (mm), A the corrected odometry."""
    x = mount.robot_T_camera()
    rot: list[float] = []
    trans: list[float] = []
    for o in observations:
        odo = o.odometry
        a = Pose2D(
            distance_scale * odo.x_m, distance_scale * odo.y_m, turn_scale * odo.theta_rad
        ).to_transform()
        diff = compose(invert(compose(x, o.camera_motion)), a, x)
        rot.append(math.degrees(float(np.linalg.norm(_rotation_vector(diff[:3, :3])))))
        trans.append(float(np.linalg.norm(diff[:3, 3])) * 1000.0)
    return tuple(rot), tuple(trans)


# -- taking the observations --------------------------------------------------------------------

# Small turns keep the marker in view; the drives are as long as the view allows, since the
# yaw comes from their direction and a millimetre of marker noise over 0.1 m is half a degree.
_TURNS: tuple[tuple[str, float], ...] = (
    ("turn", math.radians(20.0)),
    ("turn", math.radians(-40.0)),
    ("turn", math.radians(20.0)),
)
_DRIVES: tuple[tuple[str, float], ...] = (("drive", 0.2), ("drive", -0.2))
# Between rounds, face the marker again if the random errors turned the robot off it.
FACE: tuple[tuple[str, float], ...] = (("face", math.radians(2.0)),)
DEFAULT_MOTIONS: tuple[tuple[str, float], ...] = (_TURNS + _DRIVES + FACE) * 6


def observe_motions(
    look: Callable[[], np.ndarray | None],
    turn: Callable[[float], None],
    drive: Callable[[float], None],
    odometry: Callable[[], Pose2D],
    motions: Sequence[tuple[str, float]] = DEFAULT_MOTIONS,
) -> list[MotionObservation]:
    """Run ``motions`` ("turn", rad) / ("drive", m); the marker before and after each.

    look: camera_T_marker now, or None when the marker is not seen (a DataError then: the
    motions must keep the marker in view). ("face", rad): not an observation; if the marker is
    more than that bearing off the optical axis, turn to face it again, so that the random
    error of many motions does not walk the marker out of view.
    """
    out: list[MotionObservation] = []
    before = _must_see(look(), "at the start")
    for i, (kind, amount) in enumerate(motions):
        when = f"after motion {i + 1} ({kind} {amount:+.3f})"
        if kind == "face":
            bearing = marker_bearing(before)
            if abs(bearing) > amount:
                turn(bearing)
                before = _must_see(look(), when)
            continue
        odo0 = odometry()
        if kind == "turn":
            turn(amount)
        elif kind == "drive":
            drive(amount)
        else:
            raise ValueError(f"unknown motion {kind!r}")
        after = _must_see(look(), when)
        out.append(MotionObservation(before, after, odometry().relative_to(odo0), kind, amount))
        before = after
    return out


def observe_marker_motions(
    camera: Any,
    base: Any,
    spec: Any,
    camera_model: Any,
    motions: Sequence[tuple[str, float]] = DEFAULT_MOTIONS,
) -> list[MotionObservation]:
    """:func:`observe_motions` with the marker ``spec`` found in ``camera``'s frames (anything
    whose ``read()`` gives a Frame), measured with ``camera_model``, and ``base``'s turn, drive
    and odometry (a robot's devices, or the simulated world)."""
    from tropha_cli.bank.features import to_gray8
    from tropha_cli.vision.marker import estimate_marker_pose

    def look() -> np.ndarray | None:
        found = estimate_marker_pose(to_gray8(camera.read().image), spec, camera_model)
        return found.camera_T_marker if found.found else None

    return observe_motions(look, base.turn, base.drive, base.odometry, motions)


def marker_bearing(camera_T_marker: np.ndarray) -> float:
    """The turn (rad, positive left) that would bring the marker onto the optical axis."""
    x, _, z = (float(v) for v in camera_T_marker[:3, 3])
    # OpenCV optical frame: x right, z forward; a marker to the right needs a right (negative) turn.
    return -math.atan2(x, z)


def _must_see(pose: np.ndarray | None, when: str) -> np.ndarray:
    if pose is None:
        raise DataError(
            f"calibration: the marker was not seen {when}",
            hint="start in front of the marker (0.3-0.6 m, facing it) and keep the motions small",
        )
    return pose
