"""What docking needs to know of each receiver type and of the transmitter itself.

Pure: built from the bank's robot descriptions (``robots.toml``, kept in the bank file) and the
dock references. A receiver type's description for docking (in its ``[robot.NAME]`` table):

- ``coil_view_deg``: the viewpoint from which the coil side is seen (the coil faces that way);
- ``coil_xy_mm = [x, y]``: the receiver coil's centre in the receiver's frame (REP 103, origin on
  the floor under the body's centre), on the coil side;
- ``view_distance_m`` and ``view_focal_px``: how far from the robot and with what focal length
  the bank views were taken (the range from a bank match scales with them).

The transmitter: its camera, the camera mount, and where its coil is (``coil_x_m`` ahead of the
base origin, facing forward; the coils face each other ``gap_m`` apart when docked).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from tropha_cli.bank.model import Bank, RobotInfo
from tropha_cli.dock.procedure.reference import DockReference
from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.vision.camera import CameraModel

REQUIRED_KEYS = ("coil_xy_mm", "view_distance_m", "view_focal_px")


@dataclass(frozen=True)
class Transmitter:
    """The transmitter robot's camera, mount and coil (metres)."""

    camera: CameraModel
    mount: CameraMount
    coil_x_m: float
    gap_m: float


@dataclass(frozen=True)
class ReceiverType:
    """One receiver type as docking sees it (see the module docstring)."""

    name: str
    index: int  # robot index in the bank
    coil_view_deg: float
    coil_xy_m: tuple[float, float]
    view_distance_m: float
    view_focal_px: float
    dock: DockReference

    @property
    def coil_normal(self) -> tuple[float, float]:
        """The coil side's outward normal in the receiver frame: towards the coil viewpoint."""
        a = math.radians(self.coil_view_deg)
        return math.sin(a), -math.cos(a)

    def dock_pose(self, transmitter: Transmitter, standoff_m: float = 0.0) -> Pose2D:
        """The transmitter's pose in the receiver frame with the coils face to face.

        standoff_m: further back along the coil's axis (a staging pose in front of the dock).
        """
        nx, ny = self.coil_normal
        d = transmitter.coil_x_m + transmitter.gap_m + standoff_m
        x, y = self.coil_xy_m
        return Pose2D(x + d * nx, y + d * ny, math.atan2(-ny, -nx))


def receiver_types(
    bank: Bank, references: Mapping[str, DockReference], bank_name: str
) -> list[ReceiverType]:
    """Every bank robot as a receiver type; DataError naming what a robot lacks for docking."""
    out = []
    for index, robot in enumerate(bank.robots):
        ref = references.get(robot.name)
        if ref is None:
            raise DataError(
                f"no dock reference for robot {robot.name!r} of bank {bank_name}",
                hint=f"train one with 'tropha dock train' at its docking pose and give it for "
                f"{robot.name} (known: {', '.join(sorted(references)) or 'none'})",
            )
        out.append(_receiver(index, robot, ref, bank_name))
    return out


def _receiver(index: int, robot: RobotInfo, ref: DockReference, bank_name: str) -> ReceiverType:
    missing = [k for k in REQUIRED_KEYS if k not in robot.extra]
    if robot.coil_view_deg is None:
        missing.insert(0, "coil_view_deg")
    if missing:
        raise DataError(
            f"robot {robot.name!r} of bank {bank_name} lacks what docking needs: "
            f"{', '.join(missing)}",
            hint="add them to its [robot.NAME] table in robots.toml and rebuild the bank "
            "(coil_view_deg, coil_xy_mm = [x, y], view_distance_m, view_focal_px)",
        )
    xy = robot.extra["coil_xy_mm"]
    if not (isinstance(xy, list) and len(xy) == 2 and all(isinstance(v, int | float) for v in xy)):
        raise DataError(
            f"robot {robot.name!r} of bank {bank_name}: coil_xy_mm must be [x, y] in mm",
            hint="for example coil_xy_mm = [0.0, -150.0] for a coil on the right side",
        )
    for key in ("view_distance_m", "view_focal_px"):
        value = robot.extra[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
            raise DataError(
                f"robot {robot.name!r} of bank {bank_name}: {key} must be a positive number",
                hint="the distance (m) and focal length (px) of the camera that took the bank views",
            )
    return ReceiverType(
        name=robot.name,
        index=index,
        coil_view_deg=float(robot.coil_view_deg),  # type: ignore[arg-type]
        coil_xy_m=(float(xy[0]) / 1000.0, float(xy[1]) / 1000.0),
        view_distance_m=float(robot.extra["view_distance_m"]),
        view_focal_px=float(robot.extra["view_focal_px"]),
        dock=ref,
    )
