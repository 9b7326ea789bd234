"""The dock reference file: round trip, and references made with another camera."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from tropha_cli.dock.procedure.reference import (
    DockReference,
    camera_mismatch,
    check_camera,
    check_image_size,
    parse_reference,
    reference_to_toml,
)
from tropha_cli.dock.run.files import load_reference, save_reference
from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import make_transform, rpy_to_matrix
from tropha_cli.vision.camera import CameraModel

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

CAMERA = CameraModel.from_fov(640, 480, 600.0, dist_coeffs=(-0.12, 0.05, 0.001, -0.0005, 0.01))
REF = DockReference(
    make_transform(rpy_to_matrix(2.9, 0.1, -0.2), (0.01, -0.02, 0.5)),
    "chessboard:7x6:30",
    CameraMount(0.15, 0.0, 0.45, 0.0, math.radians(30), 0.0),
    CAMERA,
    0.042,
)


def test_round_trip_through_a_file(tmp_path: Path) -> None:
    path = tmp_path / "dock_ref.toml"
    save_reference(path, REF)
    back = load_reference(path)
    np.testing.assert_allclose(back.ca_T_m, REF.ca_T_m, atol=1e-12)
    np.testing.assert_allclose(back.mount.robot_T_camera(), REF.mount.robot_T_camera(), atol=1e-12)
    np.testing.assert_allclose(back.camera.camera_matrix, CAMERA.camera_matrix)
    np.testing.assert_allclose(back.camera.dist_coeffs, CAMERA.dist_coeffs)
    assert back.camera.image_size == (640, 480)
    assert back.marker == REF.marker and back.reprojection_px == pytest.approx(0.042)
    assert camera_mismatch(back.camera, CAMERA) is None


def test_same_camera_recalibrated_is_accepted() -> None:
    k = CAMERA.camera_matrix.copy()
    k[0, 0] += 1.0  # 1 px in 600: a recalibration, not another camera
    assert camera_mismatch(CAMERA, CameraModel(k, CAMERA.dist_coeffs, CAMERA.image_size)) is None


@pytest.mark.parametrize(
    "other, words",
    [
        (CameraModel.from_fov(1280, 720, 900.0), "image size 1280x720"),
        (
            CameraModel.from_fov(640, 480, 640.0, CAMERA.dist_coeffs),
            "fx 640.0 px instead of 600.0 px",
        ),
        (CameraModel.from_fov(640, 480, 600.0, (0.2, 0.0, 0.0, 0.0, 0.0)), "distortion"),
    ],
)
def test_another_camera_is_reported(other: CameraModel, words: str) -> None:
    with pytest.raises(DataError) as err:
        check_camera(REF, other, "dock_ref.toml", "camera file cam2.yaml")
    assert "dock_ref.toml was made with another camera" in err.value.message
    assert words in err.value.message and "cam2.yaml" in err.value.message
    assert err.value.hint and "train" in err.value.hint


def test_image_of_another_size_is_reported() -> None:
    check_image_size(REF, (640, 480), "dock_ref.toml", "a.png")
    with pytest.raises(DataError, match="another camera: image b.png is 800x600"):
        check_image_size(REF, (800, 600), "dock_ref.toml", "b.png")


def test_bad_reference_files(tmp_path: Path) -> None:
    good = tomllib.loads(reference_to_toml(REF))
    with pytest.raises(DataError, match="not a tropha dock reference"):
        parse_reference({**good, "format": "something"}, "x.toml")
    with pytest.raises(DataError, match="version 7"):
        parse_reference({**good, "version": 7}, "x.toml")
    bad_rotation = {
        **good,
        "ca_T_m": {**good["ca_T_m"], "rotation": np.diag([1, 1, -1.0]).tolist()},
    }
    with pytest.raises(DataError, match="not a rotation"):
        parse_reference(bad_rotation, "x.toml")
    no_camera = {k: v for k, v in good.items() if k != "camera"}
    with pytest.raises(DataError, match="no \\[camera\\]"):
        parse_reference(no_camera, "x.toml")
    with pytest.raises(DataError, match="does not exist"):
        load_reference(tmp_path / "missing.toml")


def test_a_bad_marker_spec_in_the_file_names_the_file_not_the_option(tmp_path: Path) -> None:
    """Issue: a bad spec inside a dock reference was reported as a bad --marker option."""
    path = tmp_path / "dock_ref.toml"
    path.write_text(reference_to_toml(REF).replace("chessboard:7x6:30", "chessboard:7y6:30"))
    with pytest.raises(DataError) as err:
        load_reference(path)
    assert err.value.message.startswith(
        f"{path}: field 'marker' 'chessboard:7y6:30' does not parse"
    )
    assert "--marker" not in err.value.message and err.value.exit_code == 3


def test_unknown_and_mistyped_fields_are_named(tmp_path: Path) -> None:
    good = tomllib.loads(reference_to_toml(REF))
    with pytest.raises(DataError, match="x.toml: unknown field 'camera.lens'"):
        parse_reference({**good, "camera": {**good["camera"], "lens": "wide"}}, "x.toml")
    with pytest.raises(DataError, match="unknown field 'trained_at'"):
        parse_reference({**good, "trained_at": "noon"}, "x.toml")
    with pytest.raises(DataError, match="field 'marker' must be a string, not 7"):
        parse_reference({**good, "marker": 7}, "x.toml")
    with pytest.raises(DataError, match="field 'ca_T_m.translation_mm' is not a 3 array"):
        parse_reference({**good, "ca_T_m": {**good["ca_T_m"], "translation_mm": [1, 2]}}, "x.toml")
    with pytest.raises(DataError, match="x.toml: missing field 'mount.z_mm'"):
        mount = {k: v for k, v in good["mount"].items() if k != "z_mm"}
        parse_reference({**good, "mount": mount}, "x.toml")
