"""The camera mount file: parsing, the optical frame it implies, and its bad inputs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tropha_cli.errors import DataError
from tropha_cli.geometry.mount_file import load_mount_file, mount_to_table, parse_mount
from tropha_cli.geometry.transforms import rpy_to_matrix

GOOD = """
[mount]
x_mm = 120.0
y_mm = -15
z_mm = 250.0
roll_deg = 0.0
pitch_deg = 10.0
yaw_deg = -5.0
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "mount.toml"
    path.write_text(text)
    return path


def test_load_converts_to_metres_and_radians(tmp_path: Path) -> None:
    mount = load_mount_file(write(tmp_path, GOOD))
    assert (mount.x_m, mount.y_m, mount.z_m) == pytest.approx((0.12, -0.015, 0.25))
    assert math.degrees(mount.pitch_rad) == pytest.approx(10.0)
    assert math.degrees(mount.yaw_rad) == pytest.approx(-5.0)
    # Positive pitch tilts the optical axis (optical z) down towards the floor.
    optical_axis = mount.robot_T_camera()[:3, 2]
    assert optical_axis[2] == pytest.approx(-math.sin(math.radians(10.0)))


def test_zero_mount_looks_straight_ahead() -> None:
    zeros = {
        "mount": dict.fromkeys(("x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg"), 0)
    }
    t = parse_mount(zeros, "m.toml").robot_T_camera()
    np.testing.assert_allclose(t[:3, 2], [1, 0, 0])  # optical axis = robot forward
    np.testing.assert_allclose(t[:3, 0], [0, -1, 0])  # image right = robot right


def test_rotation_matrix_instead_of_angles() -> None:
    r = rpy_to_matrix(0.1, 0.2, -0.3)
    doc = {"mount": {"x_mm": 1, "y_mm": 2, "z_mm": 3, "rotation": r.tolist()}}
    mount = parse_mount(doc, "m.toml")
    np.testing.assert_allclose(mount.robot_T_body()[:3, :3], r, atol=1e-12)


def test_table_round_trip() -> None:
    mount = parse_mount(
        {"mount": {"x_mm": 5, "y_mm": 6, "z_mm": 7, "roll_deg": 1, "pitch_deg": 2, "yaw_deg": 3}},
        "m",
    )
    again = parse_mount({"mount": mount_to_table(mount)}, "again")
    np.testing.assert_allclose(again.robot_T_camera(), mount.robot_T_camera(), atol=1e-12)


@pytest.mark.parametrize("missing", ["x_mm", "z_mm", "pitch_deg", "yaw_deg"])
def test_missing_field_is_named(tmp_path: Path, missing: str) -> None:
    text = "\n".join(line for line in GOOD.splitlines() if not line.startswith(missing))
    path = write(tmp_path, text)
    with pytest.raises(DataError) as err:
        load_mount_file(path)
    assert missing in err.value.message and str(path) in err.value.message
    assert err.value.hint and "x_mm" in err.value.hint


@pytest.mark.parametrize(
    "matrix, words",
    [
        ([[1, 0, 0], [0, 1, 0], [0, 0, -1]], "not a rotation"),  # a reflection
        ([[2, 0, 0], [0, 1, 0], [0, 0, 1]], "not a rotation"),  # a scale
        ([[1, 0, 0], [0, 1, 0]], "3x3"),
        ("identity", "3x3"),
    ],
)
def test_non_rotation_is_rejected(matrix: object, words: str) -> None:
    doc = {"mount": {"x_mm": 0, "y_mm": 0, "z_mm": 0, "rotation": matrix}}
    with pytest.raises(DataError, match=words):
        parse_mount(doc, "m.toml")


@pytest.mark.parametrize(
    "doc, words",
    [
        ({}, "no \\[mount\\] table"),
        (
            {
                "mount": {
                    "x_mm": 0,
                    "y_mm": 0,
                    "z_mm": 0,
                    "roll_deg": 0,
                    "pitch_deg": 0,
                    "yaw_deg": "ten",
                }
            },
            "yaw_deg",
        ),
        (
            {
                "mount": {
                    "x_mm": 0,
                    "y_mm": 0,
                    "z_mm": 0,
                    "roll_deg": 0,
                    "pitch_deg": 0,
                    "yaw_deg": 0,
                    "x_m": 1,
                }
            },
            "unknown field 'mount.x_m'",
        ),
        (
            {
                "mount": {
                    "x_mm": 0,
                    "y_mm": 0,
                    "z_mm": 0,
                    "yaw_deg": 0,
                    "rotation": np.eye(3).tolist(),
                }
            },
            "both",
        ),
        (
            {
                "mount": {
                    "x_mm": float("nan"),
                    "y_mm": 0,
                    "z_mm": 0,
                    "roll_deg": 0,
                    "pitch_deg": 0,
                    "yaw_deg": 0,
                }
            },
            "x_mm",
        ),
    ],
)
def test_bad_mount_tables(doc: dict, words: str) -> None:
    with pytest.raises(DataError, match=words):
        parse_mount(doc, "m.toml")


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="does not exist"):
        load_mount_file(tmp_path / "nope.toml")
    with pytest.raises(DataError, match="not valid TOML"):
        load_mount_file(write(tmp_path, "[mount\nx_mm = 1"))
