"""Raw image encodings, camera models and odometry from every message type a bag may carry."""

from __future__ import annotations

import base64
import math
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from tropha_cli.errors import DataError
from tropha_cli.logs import sensor_messages as sm


def _scene() -> np.ndarray:
    """A smooth BGR test image (demosaicing and chroma subsampling blur edges)."""
    y, x = np.mgrid[0:48, 0:64]
    return np.dstack([x * 4, y * 5, 255 - x * 3]).astype(np.uint8)


def _bayer(bgr: np.ndarray, pattern: str) -> np.ndarray:
    """The mosaic a sensor with ``pattern`` (rggb ...) takes of ``bgr``."""
    channel = {"r": 2, "g": 1, "b": 0}
    out = np.zeros(bgr.shape[:2], np.uint8)
    for i, colour in enumerate(pattern):
        dy, dx = divmod(i, 2)
        out[dy::2, dx::2] = bgr[dy::2, dx::2, channel[colour]]
    return out


@pytest.mark.parametrize("pattern", ["rggb", "bggr", "gbrg", "grbg"])
def test_bayer_images_are_demosaiced_in_their_own_pattern(pattern: str) -> None:
    bgr = _scene()
    mosaic = _bayer(bgr, pattern)
    got = sm.decode_raw(f"bayer_{pattern}8", 64, 48, 64, mosaic.tobytes())
    inner = (slice(2, -2), slice(2, -2))
    # Right pattern: within a few grey levels of the scene; a wrong one swaps red and blue.
    assert np.abs(got[inner].astype(int) - bgr[inner]).max() <= 8


@pytest.mark.parametrize(
    ("encoding", "conversion"),
    [("yuv422", cv2.COLOR_BGR2YUV_UYVY), ("yuv422_yuy2", cv2.COLOR_BGR2YUV_YUY2)],
)
def test_yuv422_images_convert_to_bgr(encoding: str, conversion: int) -> None:
    bgr = _scene()
    packed = cv2.cvtColor(bgr, conversion)  # (H, W, 2)
    got = sm.decode_raw(encoding, 64, 48, 128, packed.tobytes())
    assert got.shape == bgr.shape and np.abs(got.astype(int) - bgr).mean() < 4


def test_every_plain_layout_with_row_padding_and_byte_order() -> None:
    bgr = _scene()
    rgb, gray = bgr[..., ::-1], cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    alpha = np.full(gray.shape + (1,), 200, np.uint8)
    cases = {
        "bgr8": (bgr, bgr), "rgb8": (rgb, bgr), "mono8": (gray, gray),
        "bgra8": (np.concatenate([bgr, alpha], 2), bgr),
        "rgba8": (np.concatenate([rgb, alpha], 2), bgr),
    }  # fmt: skip
    for encoding, (pixels, expected) in cases.items():
        row = pixels.reshape(48, -1)
        padded = np.hstack([row, np.zeros((48, 5), np.uint8)])  # step > width * channels
        got = sm.decode_raw(encoding, 64, 48, padded.shape[1], padded.tobytes())
        assert np.array_equal(got, expected), encoding
    deep = (np.arange(48 * 64, dtype=np.uint16) * 13).reshape(48, 64)
    assert np.array_equal(sm.decode_raw("mono16", 64, 48, 128, deep.astype("<u2").tobytes()), deep)
    big = sm.decode_raw("mono16", 64, 48, 128, deep.astype(">u2").tobytes(), bigendian=True)
    assert np.array_equal(big, deep)


def test_an_unknown_or_short_image_is_a_data_error_naming_it() -> None:
    with pytest.raises(DataError, match="'32FC1' is not supported") as err:
        sm.decode_raw("32FC1", 4, 4, 16, bytes(64))
    assert "bayer_rggb8" in (err.value.hint or "")
    with pytest.raises(DataError, match="needs 48 bytes .* holds 10"):
        sm.decode_raw("rgb8", 4, 4, 12, bytes(10))


def test_foxglove_json_raw_image_and_calibration_read_like_ros_ones() -> None:
    bgr = _scene()
    msg = SimpleNamespace(
        timestamp=SimpleNamespace(sec=3, nsec=5), width=64, height=48, encoding="rgb8", step=0,
        data=base64.b64encode(bgr[..., ::-1].tobytes()).decode(),
    )  # fmt: skip
    assert np.array_equal(sm.image_of("foxglove.RawImage", msg), bgr)
    assert sm.stamp_ns("foxglove.RawImage", msg) == 3_000_000_005
    k = [100.0, 0, 32, 0, 100.0, 24, 0, 0, 1]
    fox = SimpleNamespace(
        K=k, D=[0.1, 0, 0, 0, 0], width=64, height=48, distortion_model="plumb_bob"
    )
    ros = SimpleNamespace(
        k=k, d=[0.1, 0, 0, 0, 0], width=64, height=48, distortion_model="plumb_bob"
    )
    a, b = (
        sm.camera_of("foxglove.CameraCalibration", fox),
        sm.camera_of("sensor_msgs/msg/CameraInfo", ros),
    )
    assert np.array_equal(a.camera_matrix, b.camera_matrix) and a.image_size == (64, 48)
    with pytest.raises(DataError, match="uncalibrated"):
        sm.camera_of(
            "sensor_msgs/msg/CameraInfo", SimpleNamespace(k=[0.0] * 9, d=[], width=1, height=1)
        )


def _transform(parent: str, child: str, x: float, yaw: float) -> SimpleNamespace:
    q = SimpleNamespace(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
    return SimpleNamespace(
        header=SimpleNamespace(frame_id=parent), child_frame_id=child,
        transform=SimpleNamespace(translation=SimpleNamespace(x=x, y=0.5, z=0.0), rotation=q),
    )  # fmt: skip


def test_odometry_from_tf_takes_odom_to_base_link_only() -> None:
    tf = SimpleNamespace(
        transforms=[_transform("map", "odom", 9.0, 0.0), _transform("odom", "base_link", 1.5, 0.3)]
    )
    pose = sm.base_in_odom(tf)
    assert pose is not None and (pose.x_m, pose.y_m) == (1.5, 0.5)
    assert pose.theta_rad == pytest.approx(0.3, abs=1e-12)
    assert sm.base_in_odom(SimpleNamespace(transforms=[_transform("map", "odom", 1, 0)])) is None
