"""Train a dock reference from one image, and measure the docking offset and plan from another.

Pure: grey images, camera models and references in; references and measurements out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tropha_cli.dock.procedure.alignment_step import DockConfig, correction_plan
from tropha_cli.dock.procedure.reference import DockReference, check_image_size
from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount, docking_offset
from tropha_cli.geometry.motion import MovePlan, plan_move
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.vision.camera import CameraModel
from tropha_cli.vision.marker import (
    DEFAULT_TIMEOUT_MS,
    MarkerPose,
    estimate_marker_pose,
    format_marker_spec,
    parse_marker_spec,
    timed_out_hint,
)


@dataclass(frozen=True)
class Measurement:
    """The docking offset seen in one image and the plan that gets there.

    offset: the docking pose in the current robot frame (found = False: no marker, no offset).
    """

    marker: MarkerPose
    offset: Pose2D | None = None
    plan: MovePlan | None = None
    to_staging: bool = False  # the plan goes to the staging pose in front of the dock first

    @property
    def found(self) -> bool:
        """Whether the marker, and so the offset, was found."""
        return self.offset is not None

    def to_json(self) -> dict:
        """The offset (mm, degrees) and plan as the CLI prints them."""
        if self.offset is None or self.plan is None:
            return {"found": False, "timed_out": self.marker.timed_out}
        return {
            "found": True,
            "x_mm": self.offset.x_m * 1000,
            "y_mm": self.offset.y_m * 1000,
            "theta_deg": math.degrees(self.offset.theta_rad),
            "distance_mm": self.offset.distance_m * 1000,
            "plan": {
                "rotate1_deg": math.degrees(self.plan.rotate1_rad),
                "straight_mm": self.plan.straight_m * 1000,
                "rotate2_deg": math.degrees(self.plan.rotate2_rad),
                "to": "staging" if self.to_staging else "dock",
            },
            "marker": self.marker.to_json(),
        }


def train_reference(
    gray: np.ndarray,
    marker_text: str,
    camera: CameraModel,
    mount: CameraMount,
    image_name: str,
    *,
    timeout_ms: float = DEFAULT_TIMEOUT_MS,
) -> tuple[DockReference, MarkerPose]:
    """The dock reference from an image taken at the docking position, and the pose it used.

    Raises DataError when the marker is not in the image (``image_name`` names it), or when
    the search for it ran out of ``timeout_ms`` (then the spec is not to blame).
    """
    spec = parse_marker_spec(marker_text)
    _check_size(gray, camera, image_name)
    pose = estimate_marker_pose(gray, spec, camera, timeout_ms=timeout_ms)
    if pose.timed_out:
        raise DataError(
            f"the search for the {spec.describe()} in {image_name} stopped at its "
            f"{timeout_ms:g} ms budget without finding it",
            hint=timed_out_hint(timeout_ms),
        )
    if not pose.found or pose.camera_T_marker is None:
        raise DataError(
            f"no {spec.describe()} found in {image_name}",
            hint="take the training image at the docking position with the whole marker in view, "
            "and check --marker (chessboards count INNER corners)",
        )
    ref = DockReference(
        pose.camera_T_marker, format_marker_spec(spec), mount, camera, pose.reprojection_px
    )
    return ref, pose


def measure_offset(
    gray: np.ndarray,
    ref: DockReference,
    image_name: str,
    ref_name: str,
    *,
    allow_reverse: bool = False,
    timeout_ms: float = DEFAULT_TIMEOUT_MS,
) -> Measurement:
    """The docking offset (Eq. 5) and the rotate / go-straight / rotate plan from one image.

    Raises DataError when the image does not come from the reference's camera (its size).
    """
    spec = parse_marker_spec(ref.marker)
    height, width = gray.shape[:2]
    check_image_size(ref, (width, height), ref_name, image_name)
    pose = estimate_marker_pose(gray, spec, ref.camera, timeout_ms=timeout_ms)
    if not pose.found or pose.camera_T_marker is None:
        return Measurement(pose)
    offset = docking_offset(pose.camera_T_marker, ref.ca_T_m, ref.mount.robot_T_camera())
    # The first move the alignment loop would run (one plan function for both): straight to the
    # dock when that turns little, else to the staging pose in front of it.
    config = DockConfig(allow_reverse=allow_reverse)
    plan = correction_plan(offset, config)
    return Measurement(pose, offset, plan, plan != plan_move(offset, allow_reverse=allow_reverse))


def _check_size(gray: np.ndarray, camera: CameraModel, image_name: str) -> None:
    height, width = gray.shape[:2]
    if (width, height) != tuple(camera.image_size):
        w, h = camera.image_size
        raise DataError(
            f"image {image_name} is {width}x{height} but the camera is calibrated for {w}x{h}",
            hint="use images from the calibrated camera at its calibrated resolution",
        )
