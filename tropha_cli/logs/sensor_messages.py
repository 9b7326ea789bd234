"""Pixels, camera models and odometry from the message types robot logs carry, whoever wrote
them: ROS 1 and ROS 2 ``sensor_msgs`` (CDR, decoded by mcap_ros2 or rosbags), foxglove's
schemas in protobuf, JSON or ros2msg (``foxglove_msgs``), ``nav_msgs/Odometry`` and TF.

A decoded message comes with attribute access whatever its encoding (protobuf objects, rosbags'
and mcap_ros2's classes, JSON as namespaces); a field is looked up by each of its spellings
(foxglove's protobuf ``K`` is ROS's ``k``). Bytes come as bytes, numpy arrays or (JSON) base64.
Raw images follow ``sensor_msgs/image_encodings``: Bayer patterns are demosaiced and YUV 4:2:2
converted with OpenCV, as cv_bridge does.
"""

from __future__ import annotations

import base64
from typing import Any

import numpy as np

from tropha_cli.errors import DataError
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.vision.camera import CameraModel

COMPRESSED_IMAGE_TYPES = (
    "sensor_msgs/msg/CompressedImage",
    "foxglove.CompressedImage",
    "foxglove_msgs/msg/CompressedImage",
)
RAW_IMAGE_TYPES = ("sensor_msgs/msg/Image", "foxglove.RawImage", "foxglove_msgs/msg/RawImage")
IMAGE_TYPES = COMPRESSED_IMAGE_TYPES + RAW_IMAGE_TYPES
CAMERA_TYPES = (
    "sensor_msgs/msg/CameraInfo",
    "foxglove.CameraCalibration",
    "foxglove_msgs/msg/CameraCalibration",
)
ODOMETRY_TYPES = ("nav_msgs/msg/Odometry",)
TF_TYPES = ("tf2_msgs/msg/TFMessage",)

# encoding -> (numpy dtype, channels, OpenCV conversion to BGR or None). cv_bridge's Bayer
# mapping: OpenCV names a pattern by its second row, so ROS's rggb is OpenCV's BG.
_ENCODINGS: dict[str, tuple[Any, int, str | None]] = {
    "mono8": (np.uint8, 1, None), "8UC1": (np.uint8, 1, None),
    "mono16": (np.uint16, 1, None), "16UC1": (np.uint16, 1, None),
    "bgr8": (np.uint8, 3, None), "8UC3": (np.uint8, 3, None), "rgb8": (np.uint8, 3, "COLOR_RGB2BGR"),
    "bgra8": (np.uint8, 4, "COLOR_BGRA2BGR"), "rgba8": (np.uint8, 4, "COLOR_RGBA2BGR"),
    "bgr16": (np.uint16, 3, None), "rgb16": (np.uint16, 3, "COLOR_RGB2BGR"),
    "bayer_rggb8": (np.uint8, 1, "COLOR_BayerBG2BGR"), "bayer_bggr8": (np.uint8, 1, "COLOR_BayerRG2BGR"),
    "bayer_gbrg8": (np.uint8, 1, "COLOR_BayerGR2BGR"), "bayer_grbg8": (np.uint8, 1, "COLOR_BayerGB2BGR"),
    "bayer_rggb16": (np.uint16, 1, "COLOR_BayerBG2BGR"), "bayer_bggr16": (np.uint16, 1, "COLOR_BayerRG2BGR"),
    "bayer_gbrg16": (np.uint16, 1, "COLOR_BayerGR2BGR"), "bayer_grbg16": (np.uint16, 1, "COLOR_BayerGB2BGR"),
    "yuv422": (np.uint8, 2, "COLOR_YUV2BGR_UYVY"), "uyvy": (np.uint8, 2, "COLOR_YUV2BGR_UYVY"),
    "yuv422_yuy2": (np.uint8, 2, "COLOR_YUV2BGR_YUY2"), "yuyv": (np.uint8, 2, "COLOR_YUV2BGR_YUY2"),
}  # fmt: skip
ENCODINGS = tuple(_ENCODINGS)


def field(msg: Any, *names: str, default: Any = None) -> Any:
    """The first of ``names`` that ``msg`` has (attribute, or key of a dict)."""
    for name in names:
        if isinstance(msg, dict):
            if name in msg:
                return msg[name]
        elif hasattr(msg, name):
            return getattr(msg, name)
    return default


def as_bytes(value: Any) -> bytes:
    """A bytes field as bytes: bytes, a numpy or list of ints, or base64 text (JSON)."""
    if isinstance(value, str):
        return base64.b64decode(value)
    if isinstance(value, np.ndarray):
        return value.astype(np.uint8, copy=False).tobytes()
    return bytes(value)


def stamp_ns(schema_name: str, msg: Any) -> int | None:
    """The message's own time (a ROS header's stamp, foxglove's timestamp), or None."""
    stamp = field(field(msg, "header"), "stamp") if field(msg, "header") is not None else None
    if stamp is None:
        stamp = field(msg, "timestamp")
    if stamp is None:
        return None
    sec = field(stamp, "sec", "seconds", "secs", default=0)
    nsec = field(stamp, "nanosec", "nanos", "nsec", "nsecs", default=0)
    return int(sec) * 1_000_000_000 + int(nsec)


def image_of(schema_name: str, msg: Any) -> np.ndarray:
    """The pixels of an image message: (H, W) grey or (H, W, 3) BGR; DataError saying why not."""
    if schema_name in COMPRESSED_IMAGE_TYPES:
        return _compressed(msg)
    return decode_raw(
        str(field(msg, "encoding", default="")),
        int(field(msg, "width", default=0)),
        int(field(msg, "height", default=0)),
        int(field(msg, "step", default=0)),
        as_bytes(field(msg, "data", default=b"")),
        bool(field(msg, "is_bigendian", default=False)),
    )


def _compressed(msg: Any) -> np.ndarray:
    import cv2

    buffer = np.frombuffer(as_bytes(field(msg, "data", default=b"")), dtype=np.uint8)
    image = cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED) if buffer.size else None
    if image is None:
        raise DataError(
            f"a compressed image with format {field(msg, 'format', default='')!r} "
            f"({buffer.size} bytes) is not an image OpenCV can decode",
            hint="tropha reads PNG and JPEG compressed images",
        )
    if image.ndim == 3 and image.shape[2] == 4:
        image = image[..., :3]
    return np.asarray(image)


def decode_raw(
    encoding: str, width: int, height: int, step: int, data: bytes, bigendian: bool = False
) -> np.ndarray:
    """Raw pixels in a ``sensor_msgs/image_encodings`` layout as (H, W) grey or (H, W, 3) BGR."""
    import cv2

    if encoding not in _ENCODINGS:
        raise DataError(
            f"image encoding {encoding!r} is not supported",
            hint=f"tropha reads {', '.join(ENCODINGS)}",
        )
    dtype, channels, conversion = _ENCODINGS[encoding]
    size = np.dtype(dtype).itemsize
    row_bytes = width * channels * size
    step = step or row_bytes  # foxglove's RawImage may leave it 0
    if width <= 0 or height <= 0 or step < row_bytes or len(data) < step * height:
        raise DataError(
            f"a {width}x{height} {encoding} image needs {row_bytes * height} bytes "
            f"(step {step}), the message holds {len(data)}",
            hint="the image message is damaged or its header is wrong",
        )
    rows = np.frombuffer(data, dtype=np.uint8)[: step * height].reshape(height, step)
    order = np.dtype(dtype).newbyteorder(">" if bigendian else "<")
    flat = rows[:, :row_bytes].copy().view(order).astype(dtype)
    image = flat.reshape((height, width) if channels == 1 else (height, width, channels))
    return image if conversion is None else cv2.cvtColor(image, getattr(cv2, conversion))


def camera_of(schema_name: str, msg: Any, name: str = "") -> CameraModel:
    """The intrinsics of a CameraInfo or CameraCalibration (K and D; R and P are not needed to
    undistort); DataError when the camera is uncalibrated."""
    k = np.asarray(list(field(msg, "k", "K", default=[])), dtype=np.float64)
    if k.size != 9 or not np.any(k):
        raise DataError(
            f"{name or 'the camera model'} holds no camera matrix (K is empty or all zeros): "
            "the camera is uncalibrated",
            hint="give a camera file with --camera-file",
        )
    dist = np.asarray(list(field(msg, "d", "D", default=[])), dtype=np.float64)
    if dist.size not in (0, 4, 5, 8, 12, 14):
        raise DataError(
            f"{name or 'the camera model'}'s distortion model "
            f"{field(msg, 'distortion_model', default='')!r} has {dist.size} coefficients, "
            "which OpenCV does not take",
            hint="give a camera file with --camera-file",
        )
    size = (int(field(msg, "width", default=0)), int(field(msg, "height", default=0)))
    return CameraModel(k.reshape(3, 3), dist, size, name=name)


def odometry_of(msg: Any) -> Pose2D:
    """The planar pose of a ``nav_msgs/Odometry``."""
    from tropha_cli.logs.messages import pose2d_from_pose

    return pose2d_from_pose(msg)


def base_in_odom(
    msg: Any, odom_frame: str = "odom", base_frame: str = "base_link"
) -> Pose2D | None:
    """The planar pose of ``base_frame`` in ``odom_frame`` from a TFMessage, if it has it."""
    for transform in field(msg, "transforms", default=[]):
        parent = str(transform.header.frame_id).lstrip("/")
        child = str(transform.child_frame_id).lstrip("/")
        if parent == odom_frame and child == base_frame:
            from tropha_cli.logs.messages import matrix_from_transform

            return Pose2D.from_transform(matrix_from_transform(transform))
    return None
