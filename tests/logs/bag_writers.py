"""Robot logs written by the libraries made for each format (rosbags, mcap, mcap-protobuf-support,
foxglove's schemas), not by tropha: what a user brings to ``tropha dock --replay``.

Each writer takes views (BGR uint8 images), one per 0.5 s, and writes them with a camera model
(CameraInfo, or foxglove's CameraCalibration) of the same size.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import cv2
import numpy as np

PERIOD_NS = 500_000_000
T0_NS = 1_700_000_000 * 1_000_000_000


def camera_k(width: int, height: int) -> list[float]:
    f = 1.2 * width
    return [f, 0.0, width / 2, 0.0, f, height / 2, 0.0, 0.0, 1.0]


def _png(view: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".png", view)
    assert ok
    return data.tobytes()


def _jpeg(view: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".jpg", view, [cv2.IMWRITE_JPEG_QUALITY, 95])
    assert ok
    return data.tobytes()


def _ros_messages(store, views: list[np.ndarray], kind: str, encoding: str = "rgb8"):
    """(topic, type, [(t_ns, message)]) of an image stream and its CameraInfo, as rosbags'
    classes of ``store``."""
    types = store.types
    Time = types["builtin_interfaces/msg/Time"]
    Header = types["std_msgs/msg/Header"]
    image_msgs, info_msgs = [], []
    for i, view in enumerate(views):
        t = T0_NS + i * PERIOD_NS
        stamp = Time(sec=t // 10**9, nanosec=t % 10**9)
        ros1 = "seq" in {f for f, _ in store.fielddefs["std_msgs/msg/Header"][1]}
        header = (
            Header(seq=i, stamp=stamp, frame_id="camera")
            if ros1
            else Header(stamp=stamp, frame_id="camera")
        )
        h, w = view.shape[:2]
        if kind == "compressed":
            data = np.frombuffer(_jpeg(view) if i % 2 else _png(view), dtype=np.uint8)
            fmt = "jpeg" if i % 2 else "png"
            image = types["sensor_msgs/msg/CompressedImage"](header=header, format=fmt, data=data)
        else:
            pixels = cv2.cvtColor(view, cv2.COLOR_BGR2RGB) if encoding == "rgb8" else view
            image = types["sensor_msgs/msg/Image"](
                header=header, height=h, width=w, encoding=encoding, is_bigendian=0,
                step=w * 3, data=np.ascontiguousarray(pixels).reshape(-1),
            )  # fmt: skip
        image_msgs.append((t, image))
        info_msgs.append((t, _camera_info(store, header, w, h)))
    image_type = (
        "sensor_msgs/msg/CompressedImage" if kind == "compressed" else "sensor_msgs/msg/Image"
    )
    topic = "/camera/image/compressed" if kind == "compressed" else "/camera/image_raw"
    return [
        (topic, image_type, image_msgs),
        ("/camera/camera_info", "sensor_msgs/msg/CameraInfo", info_msgs),
    ]


def _camera_info(store, header, w: int, h: int):
    types = store.types
    fields = {f for f, _ in store.fielddefs["sensor_msgs/msg/CameraInfo"][1]}
    roi = types["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    k = np.array(camera_k(w, h))
    p = np.array([k[0], 0, k[2], 0, 0, k[4], k[5], 0, 0, 0, 1, 0], dtype=np.float64)
    names = ("K", "D", "R", "P") if "K" in fields else ("k", "d", "r", "p")  # ROS 1: upper case
    arrays = dict(zip(names, (k, np.zeros(5), np.eye(3).reshape(-1), p), strict=True))
    return types["sensor_msgs/msg/CameraInfo"](
        header=header, height=h, width=w, distortion_model="plumb_bob", **arrays,
        binning_x=0, binning_y=0, roi=roi,
    )  # fmt: skip


def _motion(store, headings_rad: list[float], how: str):
    """The robot's pose at each view as nav_msgs/Odometry on /odom, or TF odom -> base_link."""
    import math

    types = store.types
    out = []
    for i, theta in enumerate(headings_rad):
        t = T0_NS + i * PERIOD_NS - 1000  # just before the image
        stamp = types["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
        header = types["std_msgs/msg/Header"](stamp=stamp, frame_id="odom")
        q = types["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2)
        )
        position = types["geometry_msgs/msg/Point"](x=0.1 * i, y=0.0, z=0.0)
        if how == "odom":
            pose = types["geometry_msgs/msg/Pose"](position=position, orientation=q)
            twist = types["geometry_msgs/msg/Twist"](
                linear=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                angular=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            )
            out.append((t, types["nav_msgs/msg/Odometry"](
                header=header, child_frame_id="base_link",
                pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
            )))  # fmt: skip
        else:
            translation = types["geometry_msgs/msg/Vector3"](x=0.1 * i, y=0.0, z=0.0)
            transform = types["geometry_msgs/msg/TransformStamped"](
                header=header, child_frame_id="base_link",
                transform=types["geometry_msgs/msg/Transform"](translation=translation, rotation=q),
            )  # fmt: skip
            out.append((t, types["tf2_msgs/msg/TFMessage"](transforms=[transform])))
    if how == "odom":
        return ("/odom", "nav_msgs/msg/Odometry", out)
    return ("/tf", "tf2_msgs/msg/TFMessage", out)


def write_rosbag2(
    path: Path, views: list[np.ndarray], *, storage: str, kind: str,
    headings_rad: list[float] | None = None, motion: str = "odom", compression: str = "none",
) -> Path:  # fmt: skip
    """A rosbag2 bag folder (rosbags' writer): ``storage`` mcap or sqlite3; with
    ``headings_rad``, the robot's heading at each view as Odometry (``motion`` odom) or TF."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    writer = Writer(path, version=8, storage_plugin=plugin)
    if compression != "none":  # rosbag2's zstd, of each file or of each message
        from rosbags.rosbag2 import CompressionFormat, CompressionMode

        mode = CompressionMode.FILE if compression == "file" else CompressionMode.MESSAGE
        writer.set_compression(mode, CompressionFormat.ZSTD)
    with writer:
        streams = _ros_messages(store, views, kind)
        if headings_rad is not None:
            streams.append(_motion(store, headings_rad, motion))
        connections = {
            t: writer.add_connection(t, kind_, typestore=store) for t, kind_, _ in streams
        }
        timeline = sorted(
            (t, topic, kind_, msg) for topic, kind_, msgs in streams for t, msg in msgs
        )  # fmt: skip
        for t, topic, kind_, msg in timeline:
            writer.write(connections[topic], t, store.serialize_cdr(msg, kind_))
    return path


def write_rosbag1(path: Path, views: list[np.ndarray]) -> Path:
    """A ROS 1 bag (rosbags' writer) of CompressedImage and CameraInfo."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    with Writer(path) as writer:
        streams = _ros_messages(store, views, "compressed")
        connections = {t: writer.add_connection(t, kind, typestore=store) for t, kind, _ in streams}
        timeline = sorted((t, topic, kind, msg) for topic, kind, msgs in streams for t, msg in msgs)
        for t, topic, kind, msg in timeline:
            writer.write(connections[topic], t, store.serialize_ros1(msg, kind))
    return path


def write_foxglove_protobuf(path: Path, views: list[np.ndarray]) -> Path:
    """MCAP with foxglove.CompressedImage (png) and foxglove.CameraCalibration in protobuf,
    by mcap-protobuf-support's writer and foxglove's schemas."""
    from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
    from mcap_protobuf.writer import Writer

    with open(path, "wb") as stream, Writer(stream) as writer:
        for i, view in enumerate(views):
            t = T0_NS + i * PERIOD_NS
            h, w = view.shape[:2]
            image = CompressedImage(frame_id="camera", format="png", data=_png(view))
            image.timestamp.FromNanoseconds(t)
            calibration = CameraCalibration(
                frame_id="camera", width=w, height=h, distortion_model="plumb_bob",
                D=[0.0] * 5, K=camera_k(w, h), R=[1, 0, 0, 0, 1, 0, 0, 0, 1], P=[0.0] * 12,
            )  # fmt: skip
            calibration.timestamp.FromNanoseconds(t)
            writer.write_message("/camera/calibration", calibration, log_time=t, publish_time=t)
            writer.write_message("/camera/image", image, log_time=t, publish_time=t)
    return path


def write_foxglove_json(path: Path, views: list[np.ndarray]) -> Path:
    """MCAP with foxglove.RawImage (rgb8) and foxglove.CameraCalibration as JSON messages
    (jsonschema schemas, bytes in base64, as foxglove's JSON schemas define them)."""
    from mcap.writer import Writer

    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="mcap python")
        raw = writer.register_schema("foxglove.RawImage", "jsonschema", b'{"type": "object"}')
        cal = writer.register_schema(
            "foxglove.CameraCalibration", "jsonschema", b'{"type": "object"}'
        )
        image_channel = writer.register_channel("/camera/raw", "json", raw)
        cal_channel = writer.register_channel("/camera/calibration", "json", cal)
        for i, view in enumerate(views):
            t = T0_NS + i * PERIOD_NS
            h, w = view.shape[:2]
            stamp = {"sec": t // 10**9, "nsec": t % 10**9}
            rgb = cv2.cvtColor(view, cv2.COLOR_BGR2RGB)
            image = {
                "timestamp": stamp, "frame_id": "camera", "width": w, "height": h,
                "encoding": "rgb8", "step": w * 3,
                "data": base64.b64encode(rgb.tobytes()).decode("ascii"),
            }  # fmt: skip
            calibration = {
                "timestamp": stamp, "frame_id": "camera", "width": w, "height": h,
                "distortion_model": "plumb_bob", "D": [0.0] * 5, "K": camera_k(w, h),
                "R": [1, 0, 0, 0, 1, 0, 0, 0, 1], "P": [0.0] * 12,
            }  # fmt: skip
            for channel, message in ((cal_channel, calibration), (image_channel, image)):
                data = json.dumps(message).encode()
                writer.add_message(channel, log_time=t, data=data, publish_time=t)
        writer.finish()
    return path


# sensor_msgs/msg/CompressedImage and its dependencies in IDL, as rosbag2 stores a ros2idl
# schema: each after a line of 80 '=' and an ``IDL: pkg/msg/Type`` line
_IDL = {
    "sensor_msgs/msg/CompressedImage": """#include "std_msgs/msg/Header.idl"
module sensor_msgs { module msg {
  struct CompressedImage {
    std_msgs::msg::Header header;
    string format;
    sequence<uint8> data;
  };
}; };
""",
    "std_msgs/msg/Header": """#include "builtin_interfaces/msg/Time.idl"
module std_msgs { module msg {
  struct Header {
    builtin_interfaces::msg::Time stamp;
    string frame_id;
  };
}; };
""",
    "builtin_interfaces/msg/Time": """module builtin_interfaces { module msg {
  struct Time {
    int32 sec;
    uint32 nanosec;
  };
}; };
""",
}


def write_ros2idl(path: Path, views: list[np.ndarray]) -> Path:
    """MCAP whose CompressedImage schema is ros2idl (CDR messages encoded by rosbags from the
    IDL), with a ros2msg CameraInfo beside it."""
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_types_from_idl, get_typestore

    separator = "=" * 80 + "\n"
    schema_text = "".join(f"{separator}IDL: {name}\n{idl}" for name, idl in _IDL.items())
    store = get_typestore(Stores.EMPTY)
    for idl in _IDL.values():  # rosbags' parser takes no #include lines
        store.register(get_types_from_idl("\n".join(x for x in idl.splitlines() if x[:1] != "#")))
    ros = _ros2_store()
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="event camera style")
        sid = writer.register_schema(
            "sensor_msgs/msg/CompressedImage", "ros2idl", schema_text.encode()
        )
        image_channel = writer.register_channel("/event_camera/image", "cdr", sid)
        info_def = ros.generate_msgdef("sensor_msgs/msg/CameraInfo", ros_version=2)[0]
        info_sid = writer.register_schema(
            "sensor_msgs/msg/CameraInfo", "ros2msg", info_def.encode()
        )
        info_channel = writer.register_channel("/event_camera/camera_info", "cdr", info_sid)
        types = store.types
        for i, view in enumerate(views):
            t = T0_NS + i * PERIOD_NS
            stamp = types["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
            header = types["std_msgs/msg/Header"](stamp=stamp, frame_id="camera")
            image = types["sensor_msgs/msg/CompressedImage"](
                header=header, format="png", data=np.frombuffer(_png(view), dtype=np.uint8)
            )
            data = store.serialize_cdr(image, "sensor_msgs/msg/CompressedImage")
            writer.add_message(image_channel, log_time=t, data=bytes(data), publish_time=t)
            ros_header = ros.types["std_msgs/msg/Header"](
                stamp=ros.types["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9),
                frame_id="camera",
            )
            info = _camera_info(ros, ros_header, view.shape[1], view.shape[0])
            info_data = ros.serialize_cdr(info, "sensor_msgs/msg/CameraInfo")
            writer.add_message(info_channel, log_time=t, data=bytes(info_data), publish_time=t)
        writer.finish()
    return path


def _ros2_store():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


_FOXGLOVE_ROS2 = {
    "foxglove_msgs/msg/RawImage": (
        "builtin_interfaces/Time timestamp\nstring frame_id\nuint32 width\nuint32 height\n"
        "string encoding\nuint32 step\nuint8[] data\n"
    ),
    "foxglove_msgs/msg/CameraCalibration": (
        "builtin_interfaces/Time timestamp\nstring frame_id\nuint32 width\nuint32 height\n"
        "string distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\n"
    ),
}


def write_foxglove_ros2(path: Path, views: list[np.ndarray]) -> Path:
    """MCAP with foxglove_msgs RawImage (bgr8) and CameraCalibration as ROS 2 CDR (ros2msg),
    as foxglove_bridge records them."""
    from mcap.writer import Writer

    from tropha_cli.logs.cdr import CdrEncoder

    time_def = "=" * 80 + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
    cdr = CdrEncoder()
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="foxglove bridge style")
        channels = {}
        for name, text in _FOXGLOVE_ROS2.items():
            cdr.register(name, text + time_def)
            sid = writer.register_schema(name, "ros2msg", (text + time_def).encode())
            topic = "/cam/raw" if name.endswith("RawImage") else "/cam/calibration"
            channels[name] = writer.register_channel(topic, "cdr", sid)
        for i, view in enumerate(views):
            t = T0_NS + i * PERIOD_NS
            h, w = view.shape[:2]
            stamp = {"sec": t // 10**9, "nanosec": t % 10**9}
            calibration = {
                "timestamp": stamp, "frame_id": "camera", "width": w, "height": h,
                "distortion_model": "plumb_bob", "d": [0.0] * 5, "k": camera_k(w, h),
                "r": [1.0, 0, 0, 0, 1, 0, 0, 0, 1], "p": [0.0] * 12,
            }  # fmt: skip
            image = {
                "timestamp": stamp, "frame_id": "camera", "width": w, "height": h,
                "encoding": "bgr8", "step": w * 3, "data": view.tobytes(),
            }  # fmt: skip
            for name, message in (
                ("foxglove_msgs/msg/CameraCalibration", calibration),
                ("foxglove_msgs/msg/RawImage", image),
            ):
                data = cdr.encode(name, message)
                writer.add_message(channels[name], log_time=t, data=data, publish_time=t)
        writer.finish()
    return path
