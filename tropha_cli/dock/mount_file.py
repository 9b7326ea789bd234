"""The camera mount file (TOML): where the camera sits on the transmitter robot (RB_T_CB).

    [mount]
    x_mm = 120.0        # camera body frame origin in the robot frame (REP 103)
    y_mm = 0.0
    z_mm = 250.0
    roll_deg = 0.0      # R = Rz(yaw) Ry(pitch) Rx(roll), as in ROS
    pitch_deg = 10.0    # positive pitch tilts the optical axis down
    yaw_deg = 0.0

Instead of the three angles, ``rotation = [[...], [...], [...]]`` (3x3, rows) may be given; it
must be a proper rotation. The OpenCV optical frame follows by the fixed REP 103 rotation.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import is_rotation, matrix_to_rpy

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

POSITION_KEYS = ("x_mm", "y_mm", "z_mm")
ANGLE_KEYS = ("roll_deg", "pitch_deg", "yaw_deg")
MOUNT_HINT = (
    "a mount file has a [mount] table with x_mm, y_mm, z_mm, roll_deg, pitch_deg, yaw_deg "
    "(all zeros = camera at the robot origin looking straight ahead)"
)


def _number(table: Mapping[str, Any], key: str, source: str) -> float:
    """The finite number ``table[key]``, or a DataError naming the field."""
    if key not in table:
        raise DataError(f"{source}: [mount] has no {key}", hint=MOUNT_HINT)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise DataError(
            f"{source}: [mount] {key} = {value!r} is not a finite number", hint=MOUNT_HINT
        )
    return float(value)


def _rotation(value: Any, source: str) -> np.ndarray:
    """The (3, 3) rotation matrix given as ``rotation``, or a DataError saying what is wrong."""
    try:
        matrix = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        matrix = np.zeros(0)
    if matrix.shape != (3, 3):
        raise DataError(
            f"{source}: [mount] rotation is not a 3x3 matrix of numbers",
            hint="write rotation = [[r11, r12, r13], [r21, r22, r23], [r31, r32, r33]]",
        )
    if not is_rotation(matrix, tol=1e-4):
        det = float(np.linalg.det(matrix))
        raise DataError(
            f"{source}: [mount] rotation is not a rotation matrix (R^T R != I or det = {det:.4g})",
            hint="give an orthonormal matrix with determinant +1, or use roll_deg, pitch_deg, yaw_deg",
        )
    return matrix


def parse_mount(document: Mapping[str, Any], source: str) -> CameraMount:
    """The camera mount described by a parsed mount file; ``source`` names it in errors."""
    table = document.get("mount")
    if not isinstance(table, Mapping):
        raise DataError(f"{source}: no [mount] table", hint=MOUNT_HINT)
    known = {*POSITION_KEYS, *ANGLE_KEYS, "rotation"}
    unknown = sorted(set(table) - known)
    if unknown:
        raise DataError(f"{source}: [mount] has unknown field {unknown[0]!r}", hint=MOUNT_HINT)
    x_mm, y_mm, z_mm = (_number(table, key, source) for key in POSITION_KEYS)
    if "rotation" in table:
        given = [key for key in ANGLE_KEYS if key in table]
        if given:
            raise DataError(
                f"{source}: [mount] gives both rotation and {given[0]}",
                hint="give either the rotation matrix or roll_deg, pitch_deg, yaw_deg, not both",
            )
        roll, pitch, yaw = matrix_to_rpy(_rotation(table["rotation"], source))
    else:
        roll, pitch, yaw = (math.radians(_number(table, key, source)) for key in ANGLE_KEYS)
    return CameraMount(x_mm / 1000, y_mm / 1000, z_mm / 1000, roll, pitch, yaw)


def mount_to_table(mount: CameraMount) -> dict[str, float]:
    """The ``[mount]`` table (mm, degrees) that :func:`parse_mount` reads back as ``mount``."""
    return {
        "x_mm": mount.x_m * 1000,
        "y_mm": mount.y_m * 1000,
        "z_mm": mount.z_m * 1000,
        "roll_deg": math.degrees(mount.roll_rad),
        "pitch_deg": math.degrees(mount.pitch_rad),
        "yaw_deg": math.degrees(mount.yaw_rad),
    }


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """Read a TOML file, turning a missing or malformed file into a DataError naming it."""
    path = Path(path)
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise DataError(f"{what} {path} does not exist", hint="check the path") from None
    except (OSError, UnicodeDecodeError) as err:
        raise DataError(f"cannot read {what} {path}: {err}") from err
    except tomllib.TOMLDecodeError as err:
        raise DataError(f"{what} {path} is not valid TOML: {err}", hint="fix the syntax") from err


def load_mount_file(path: Path) -> CameraMount:
    """Read a mount file (TOML) into a :class:`CameraMount`."""
    return parse_mount(read_toml(path, "mount file"), str(path))
