"""Run the mount and odometry calibrations on a transmitter profile's devices.

The robot must stand in front of a receiver's marker (0.3-0.6 m, facing it); with the
simulated parts of ``rigs/transmitter-sim.toml`` set ``[sim] start = "staging"`` (e.g.
``--set sim.start=staging``), which places it 0.4 m back from the docking pose.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from tropha_cli.dock.calibration.mount import (
    DEFAULT_MOTIONS,
    MotionObservation,
    MountCalibration,
    calibrate_mount,
    observe_marker_motions,
)
from tropha_cli.dock.calibration.odometry import (
    ODOMETRY_MOTIONS,
    OdometryCalibration,
    calibrate_odometry,
)
from tropha_cli.dock.run.profile import TransmitterProfile
from tropha_cli.errors import DataError

COARSE_MOTIONS = DEFAULT_MOTIONS[:5]  # +20, -40, +20 deg, +-0.2 m


@contextmanager
def _motions(
    profile: TransmitterProfile, robot: str | None
) -> Iterator[Callable[[Sequence[tuple[str, float]]], list[MotionObservation]]]:
    """The profile's devices opened; yields a function that runs motions and observes them."""
    from tropha_cli.dock.run.files import load_reference
    from tropha_cli.dock.run.transmitter import open_transmitter
    from tropha_cli.vision.camera_file import load_camera_file
    from tropha_cli.vision.marker import parse_marker_spec

    name = robot or profile.sim.receiver
    if name not in profile.dock.refs:
        raise DataError(
            f"{profile.source}: no [dock.refs] entry for receiver {name!r}",
            hint=f"pass --robot with one of {', '.join(sorted(profile.dock.refs))}",
        )
    spec = parse_marker_spec(load_reference(profile.dock.refs[name]).marker)
    camera_model = load_camera_file(profile.camera.camera_file)
    with open_transmitter(profile) as (devices, _):
        camera = devices.camera
        base: Any = devices.base

        def run(motions: Sequence[tuple[str, float]]) -> list[MotionObservation]:
            return observe_marker_motions(camera, base, spec, camera_model, motions)

        try:
            yield run
        finally:
            base.stop()


def run_mount_calibration(
    profile: TransmitterProfile, robot: str | None = None
) -> MountCalibration:
    """Small turns and drives in front of the marker; the mount (z kept from the mount file)."""
    from tropha_cli.geometry.mount_file import load_mount_file

    z_m = load_mount_file(profile.camera.mount_file).z_m
    with _motions(profile, robot) as run:
        observations = run(DEFAULT_MOTIONS)
    return calibrate_mount(observations, z_m)


@dataclass(frozen=True)
class BaseCalibration:
    """The odometry calibration and the profile's wheel geometry, before and corrected."""

    odometry: OdometryCalibration
    wheel_base_mm: tuple[float, float]
    wheel_diameter_mm: tuple[float, float]

    def set_lines(self) -> list[str]:
        """The ``--set`` overrides (and profile lines) that apply the correction."""
        return [
            f"base.wheel_base_mm={self.wheel_base_mm[1]:.2f}",
            f"base.wheel_diameter_mm={self.wheel_diameter_mm[1]:.3f}",
        ]

    def to_json(self) -> dict[str, Any]:
        return {
            **self.odometry.to_json(),
            "wheel_base_mm": {"profile": self.wheel_base_mm[0], "corrected": self.wheel_base_mm[1]},
            "wheel_diameter_mm": {
                "profile": self.wheel_diameter_mm[0],
                "corrected": self.wheel_diameter_mm[1],
            },
            "set": self.set_lines(),
        }


def run_base_calibration(
    profile: TransmitterProfile,
    robot: str | None = None,
) -> BaseCalibration:
    """Full turns and drives in front of the marker, measured with the profile's mount.

    First the small motions of the mount calibration give a coarse turn factor; the full
    turns are then commanded as 360 deg / that factor, so even a badly wrong base (420 deg
    for a commanded 360) comes back with the marker in view.
    """
    from tropha_cli.geometry.mount_file import load_mount_file

    mount = load_mount_file(profile.camera.mount_file)
    with _motions(profile, robot) as run:
        # One round of the small motions: a coarse factor is all the full turns need.
        coarse = calibrate_odometry(run(COARSE_MOTIONS), mount)
        motions = [
            (kind, amount / coarse.turn_scale if kind == "turn" else amount)
            for kind, amount in ODOMETRY_MOTIONS
        ]
        obs = run(motions)
    odo = calibrate_odometry(obs, mount)
    b = profile.base
    base_mm, diameter_mm = b.wheel_base_mm, b.wheel_diameter_mm
    new_base, new_diameter = odo.corrected(base_mm, diameter_mm)
    return BaseCalibration(odo, (base_mm, new_base), (diameter_mm, new_diameter))
