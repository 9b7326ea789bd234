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
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tropha_cli.config import Document, Table, read_document
from tropha_cli.config import document as config_document
from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import is_rotation, matrix_to_rpy

POSITION_KEYS = ("x_mm", "y_mm", "z_mm")
ANGLE_KEYS = ("roll_deg", "pitch_deg", "yaw_deg")
MOUNT_HINT = (
    "a mount file has a [mount] table with x_mm, y_mm, z_mm, roll_deg, pitch_deg, yaw_deg "
    "(all zeros = camera at the robot origin looking straight ahead)"
)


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


def parse_mount(document: Mapping[str, Any] | Table, source: str = "") -> CameraMount:
    """The camera mount described by a parsed mount file; ``source`` names it in errors.

    ``document`` is the decoded file, or the :class:`~tropha_cli.config.Table` holding
    ``[mount]`` inside another file (the dock reference keeps one).
    """
    top = document if isinstance(document, Table) else doc_of(document, source).root()
    if "mount" not in top or not isinstance(top.data["mount"], Mapping):
        raise top.error("mount", "no [mount] table", hint=MOUNT_HINT)
    table = top.table("mount")
    x_mm, y_mm, z_mm = (table.number(key) for key in POSITION_KEYS)
    if "rotation" in table:
        given = [key for key in ANGLE_KEYS if key in table]
        if given:
            raise table.error(
                given[0],
                f"[mount] gives both rotation and {given[0]}",
                hint="give either the rotation matrix or roll_deg, pitch_deg, yaw_deg, not both",
            )
        roll, pitch, yaw = matrix_to_rpy(_rotation(table.raw("rotation"), table.source))
    else:
        roll, pitch, yaw = (math.radians(table.number(key)) for key in ANGLE_KEYS)
    table.done()
    return CameraMount(x_mm / 1000, y_mm / 1000, z_mm / 1000, roll, pitch, yaw)


def doc_of(document: Mapping[str, Any], source: str) -> Document:
    """A mount file's decoded data as a config document (its errors point at the format)."""
    return config_document(document, source, "mount file", MOUNT_HINT)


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


def mount_file_text(mount: CameraMount) -> str:
    """The ``mount.toml`` text of a calibrated mount (z kept from the mount file: unobservable)."""
    lines = [
        "# The camera mount, calibrated from base motions seen on the marker.",
        "# z_mm is the mount file's: planar motion does not observe the camera's height.",
        "[mount]",
    ]
    lines += [f"{k} = {v!r}" for k, v in mount_to_table(mount).items()]
    return "\n".join(lines) + "\n"


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """Read a TOML file, turning a missing or malformed file into a DataError naming it.

    Kept for callers that check their own tables; new readers take a :class:`Table` from
    :func:`tropha_cli.config.read_document` and get unknown-field checks for free.
    """
    return read_document(path, what).data


def load_mount_file(path: Path) -> CameraMount:
    """Read a mount file (TOML) into a :class:`CameraMount`."""
    doc = read_document(path, "mount file", hint=MOUNT_HINT)
    return parse_mount(doc.root())
