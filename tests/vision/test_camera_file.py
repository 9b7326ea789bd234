"""Camera files: OpenCV and ROS YAML round trips, format detection, and clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from tropha_cli.errors import DataError, InputError
from tropha_cli.vision.camera import CameraModel
from tropha_cli.vision.camera_file import format_camera_text, load_camera_file, save_camera_file

ROS_TEXT = """image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [535.9, 0, 342.3, 0, 536.1, 235.6, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.26, -0.03, 0.0017, -0.0003, 0.23]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [535.9, 0, 342.3, 0, 0, 536.1, 235.6, 0, 0, 0, 1, 0]
"""


def model(dist=(-0.28, 0.07, 0.001, -0.0002, 0.1)) -> CameraModel:
    k = np.array([[601.5, 0.0, 318.25], [0.0, 603.75, 241.5], [0.0, 0.0, 1.0]])
    return CameraModel(k, np.asarray(dist), (640, 480), name="front", rms_px=0.21)


@pytest.mark.parametrize("fmt", ["opencv", "ros"])
@pytest.mark.parametrize(
    "dist", [(-0.28, 0.07, 0.001, -0.0002, 0.1), (-0.2, 0.05, 0.001, 0.002, 0.01, 0.1, 0.02, 0.03)]
)
def test_round_trip(tmp_path, fmt, dist):
    original = model(dist)
    path = tmp_path / "camera.yaml"
    save_camera_file(
        path, original, fmt, extras={"per_view_errors_px": [0.2, 0.3], "board": "chessboard 9x6"}
    )
    loaded = load_camera_file(path)
    np.testing.assert_allclose(loaded.camera_matrix, original.camera_matrix, rtol=1e-12)
    np.testing.assert_allclose(loaded.dist_coeffs, original.dist_coeffs, rtol=1e-12)
    assert loaded.image_size == (640, 480)
    assert loaded.name == "front"
    assert loaded.rms_px == pytest.approx(0.21)
    assert loaded.extras["format"] == fmt
    assert loaded.extras["board"] == "chessboard 9x6"
    np.testing.assert_allclose(np.ravel(loaded.extras["per_view_errors_px"]), [0.2, 0.3])
    assert not list(tmp_path.glob(".*.tmp"))  # the atomic write left no temporary file


def test_ros_file_written_by_other_tools_loads(tmp_path):
    path = tmp_path / "ost.yaml"
    path.write_text(ROS_TEXT)
    loaded = load_camera_file(path)
    assert loaded.fx == pytest.approx(535.9) and loaded.fy == pytest.approx(536.1)
    assert loaded.cy == pytest.approx(235.6)
    np.testing.assert_allclose(loaded.dist_coeffs, [-0.26, -0.03, 0.0017, -0.0003, 0.23])
    assert loaded.name == "narrow_stereo"


def test_ros_output_has_camera_info_fields():
    text = format_camera_text(model(), "ros")
    for key in (
        "image_width:",
        "camera_matrix:",
        "distortion_model: plumb_bob",
        "rectification_matrix:",
        "projection_matrix:",
    ):
        assert key in text
    assert "!!opencv-matrix" not in text
    assert "distortion_model: rational_polynomial" in format_camera_text(model((0.1,) * 8), "ros")


def test_ros_cannot_hold_thin_prism_model():
    with pytest.raises(InputError, match="12 coefficients"):
        format_camera_text(model((0.0,) * 12), "ros")


@pytest.mark.realdata
def test_opencv_sample_left_intrinsics_loads(real_data):
    loaded = load_camera_file(real_data / "calib" / "opencv_samples" / "left_intrinsics.yml")
    # Values as printed in the file (OpenCV samples/data, output of samples/cpp/calibration.cpp).
    assert loaded.fx == pytest.approx(535.91573396163199)
    assert loaded.cx == pytest.approx(342.28315473308373)
    assert loaded.image_size == (640, 480)
    assert loaded.dist_coeffs[0] == pytest.approx(-0.26637260909660682)
    assert loaded.rms_px == pytest.approx(0.39259098975581364)


@pytest.mark.realdata
def test_stereo_file_is_an_unknown_format(real_data):
    path = real_data / "calib" / "opencv_samples" / "intrinsics.yml"
    with pytest.raises(DataError, match="no camera_matrix .*M1") as info:
        load_camera_file(path)
    assert str(path) in info.value.message
    assert "ROS camera_info" in (info.value.hint or "")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty"),
        ("camera_matrix: [1, 2\n", "not valid YAML: line 1"),
        ("M1: 3\nD1: 4\n", "no camera_matrix"),
        ("camera_matrix: 5\n", "neither"),
        (
            ROS_TEXT.replace("data: [535.9, 0, 342.3, 0, 536.1, 235.6, 0, 0, 1]", "data: [1, 2]"),
            "camera_matrix is not a 3x3",
        ),
        (ROS_TEXT.replace("image_height: 480\n", ""), "no image_height"),
        (ROS_TEXT.replace("plumb_bob", "equidistant"), "equidistant"),
        (ROS_TEXT.replace("plumb_bob", "rational_polynomial"), "needs 8 coefficients"),
        (ROS_TEXT.replace("distortion_model: plumb_bob\n", ""), "no distortion_model"),
        (ROS_TEXT.replace("image_width: 640", "image_width: wide"), "image_width"),
        (
            ROS_TEXT.replace(
                "data: [535.9, 0, 342.3, 0, 536.1, 235.6, 0, 0, 1]",
                "data: [0, 0, 342.3, 0, 536.1, 235.6, 0, 0, 1]",
            ),
            "not a camera matrix",
        ),
    ],
)
def test_malformed_files_name_the_file_and_field(tmp_path, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(DataError, match=match) as info:
        load_camera_file(path)
    assert str(path) in info.value.message
    assert info.value.hint


def test_missing_file(tmp_path):
    with pytest.raises(DataError, match="does not exist") as info:
        load_camera_file(tmp_path / "nope.yaml")
    assert "tropha calibrate" in (info.value.hint or "")


def test_opencv_missing_distortion(tmp_path):
    text = format_camera_text(model(), "opencv")
    head, _, tail = text.partition("distortion_coefficients:")
    path = tmp_path / "nodist.yaml"
    path.write_text(head + "rms" + tail.split("rms", 1)[1])
    with pytest.raises(DataError, match="no distortion_coefficients"):
        load_camera_file(path)


def test_unwritable_location_is_a_data_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(DataError, match="cannot write camera file"):
        save_camera_file(blocker / "camera.yaml", model())  # a file where a folder should be


def test_a_file_of_another_kind_is_named(tmp_path):
    import zipfile

    bank = tmp_path / "receivers.bank"
    with zipfile.ZipFile(bank, "w") as archive:
        archive.writestr("meta.npy", b"x")
    with pytest.raises(DataError, match="receivers.bank is a zip archive .*, not a camera file"):
        load_camera_file(bank)
    jpeg = tmp_path / "photo.jpg"
    jpeg.write_bytes(b"\xff\xd8\xff\xe0" + bytes(64))
    with pytest.raises(DataError, match="photo.jpg is a JPEG image, not a camera file"):
        load_camera_file(jpeg)
