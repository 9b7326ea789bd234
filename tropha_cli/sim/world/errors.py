"""The errors a real robot has, put into the simulated world: none unless asked for.

The world renders and moves as the robot really is; the procedure believes its files. So each
error is a difference between the two:

- the camera mount: the true mount is the mount file's plus ``mount_yaw_deg``, ``mount_x_mm``,
  ``mount_y_mm`` (the dock references are trained, as a user trains them, with the real camera
  and the mount file: their CA_T_M is right, their mount as off as the file);
- the wheels: each travels ``wheel_left`` / ``wheel_right`` times what odometry counts, so
  straight moves come out longer or shorter and bend, turns come out larger or smaller;
- the intrinsics: the true focal length is ``focal_scale`` times the camera file's, the true
  principal point ``centre_shift_px`` off (the references are trained with the file's camera);
- the image: sensor noise ``noise_sigma`` grey levels, a light ``gain`` and ``offset``;
- the marker: the share ``marker_hidden`` of its corner columns covered (a cable, a sticker).

Fixed errors hold for every trial; a spread draws each trial's uniformly within +- it around
them (seeded by the trial). Pure.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from tropha_cli.geometry.docking import CameraMount
from tropha_cli.vision.camera import CameraModel

NOISE_SIGMA = 2.0  # the world's own sensor noise, grey levels (docking_world.NOISE_SIGMA)
WHEEL_BASE_M = 0.235  # the Create 2's: how unequal wheels bend a straight move


@dataclass(frozen=True)
class RobotErrors:
    """How the simulated robot differs from its files; the defaults are no error at all."""

    mount_yaw_deg: float = 0.0
    mount_x_mm: float = 0.0
    mount_y_mm: float = 0.0
    wheel_left: float = 1.0
    wheel_right: float = 1.0
    focal_scale: float = 1.0
    centre_shift_px: tuple[float, float] = (0.0, 0.0)
    noise_sigma: float = NOISE_SIGMA
    gain: float = 1.0
    offset: float = 0.0
    marker_hidden: float = 0.0
    # 1: the dock references were trained before the mount moved (with the camera where
    # mount.toml says), so the mount error does not cancel in Eq. 5: a robot bumped after its
    # set-up. 0: trained with the robot as it is now.
    refs_before_error: float = 0.0

    @property
    def any(self) -> bool:
        return self != NO_ERRORS

    def true_mount(self, believed: CameraMount) -> CameraMount:
        """Where the camera really is, given what the mount file says."""
        return replace(
            believed,
            x_m=believed.x_m + self.mount_x_mm / 1000,
            y_m=believed.y_m + self.mount_y_mm / 1000,
            yaw_rad=believed.yaw_rad + math.radians(self.mount_yaw_deg),
        )

    def believed_camera(self, true: CameraModel) -> CameraModel:
        """The camera the calibration file states, given the true one."""
        k = np.array(true.camera_matrix, dtype=np.float64)
        k[0, 0] /= self.focal_scale
        k[1, 1] /= self.focal_scale
        k[0, 2] -= self.centre_shift_px[0]
        k[1, 2] -= self.centre_shift_px[1]
        return replace(true, camera_matrix=k)

    @property
    def turn_scale(self) -> float:
        """True turn / commanded: both wheels' mean travel (they turn the base together)."""
        return (self.wheel_left + self.wheel_right) / 2

    @property
    def distance_scale(self) -> float:
        return (self.wheel_left + self.wheel_right) / 2

    @property
    def bend_rad_per_m(self) -> float:
        """The heading a straight metre adds: the right wheel's extra travel over the wheel base."""
        return (self.wheel_right - self.wheel_left) / WHEEL_BASE_M

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out["centre_shift_px"] = list(self.centre_shift_px)
        return out


NO_ERRORS = RobotErrors()


@dataclass(frozen=True)
class ErrorSpread:
    """Per-trial errors: each drawn uniformly within +- these around the fixed ones."""

    mount_yaw_deg: float = 0.0
    mount_x_mm: float = 0.0
    mount_y_mm: float = 0.0
    wheel: float = 0.0  # each wheel's scale, +- (0.01: 1 %)
    focal_scale: float = 0.0

    @property
    def any(self) -> bool:
        return self != ErrorSpread()

    def draw(self, fixed: RobotErrors, rng: np.random.Generator) -> RobotErrors:
        def around(value: float, spread: float) -> float:
            return value + float(rng.uniform(-spread, spread)) if spread else value

        return replace(
            fixed,
            mount_yaw_deg=around(fixed.mount_yaw_deg, self.mount_yaw_deg),
            mount_x_mm=around(fixed.mount_x_mm, self.mount_x_mm),
            mount_y_mm=around(fixed.mount_y_mm, self.mount_y_mm),
            wheel_left=around(fixed.wheel_left, self.wheel),
            wheel_right=around(fixed.wheel_right, self.wheel),
            focal_scale=around(fixed.focal_scale, self.focal_scale),
        )

    def to_json(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


NO_SPREAD = ErrorSpread()


def parse_settings(items: tuple[str, ...], cls: type, option: str) -> Any:
    """``FIELD=VALUE`` items as an instance of ``cls`` (RobotErrors or ErrorSpread).

    ValueError names the option, the item and the fields there are (the CLI words it).
    """
    names = [f.name for f in fields(cls)]
    values: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or name not in names:
            raise ValueError(
                f"{option} {item!r}: give FIELD=VALUE, FIELD one of {', '.join(names)}"
            )
        try:
            numbers = [float(v) for v in text.split(",")]
        except ValueError:
            raise ValueError(f"{option} {item!r}: {text!r} is not a number") from None
        if not all(math.isfinite(v) for v in numbers):
            raise ValueError(f"{option} {item!r}: {text!r} is not a finite number")
        if name == "centre_shift_px":
            if len(numbers) != 2:
                raise ValueError(f"{option} {item!r}: centre_shift_px is X,Y in pixels")
            values[name] = (numbers[0], numbers[1])
        elif len(numbers) != 1:
            raise ValueError(f"{option} {item!r}: one number, not {len(numbers)}")
        else:
            values[name] = numbers[0]
    out = cls(**values)
    _check(out, option)
    return out


def _check(errors: RobotErrors | ErrorSpread, option: str) -> None:
    if isinstance(errors, ErrorSpread):
        negative = [f.name for f in fields(errors) if getattr(errors, f.name) < 0]
        if negative:
            raise ValueError(f"{option} {negative[0]}: a spread is a half-width, >= 0")
        return
    for name in ("wheel_left", "wheel_right", "focal_scale", "gain"):
        if getattr(errors, name) <= 0:
            raise ValueError(f"{option} {name}={getattr(errors, name):g}: a scale, > 0 (1: none)")
    if errors.refs_before_error not in (0.0, 1.0):
        raise ValueError(
            f"{option} refs_before_error={errors.refs_before_error:g}: 0 or 1 (a yes or no)"
        )
    if not 0.0 <= errors.marker_hidden < 1.0:
        raise ValueError(f"{option} marker_hidden={errors.marker_hidden:g}: a share, 0 <= it < 1")
    if errors.noise_sigma < 0:
        raise ValueError(f"{option} noise_sigma={errors.noise_sigma:g}: grey levels, >= 0")
