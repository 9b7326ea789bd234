"""Build ROS 2 message dicts from tropha's values, and read tropha's values back from messages.

The dicts are what ``LogWriter.write`` encodes with the schemas of ``logs/schemas.py``; every
field is filled (the CDR encoder would silently write zero for a missing one). The readers
accept the objects ``LogReader.messages`` decodes (attribute access).

Frames follow REP 103 / REP 105: ``odom`` -> ``base_link`` -> ``camera_link`` ->
``camera_optical_frame`` (OpenCV axes), static transforms on ``/tf_static``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from tropha_cli.errors import DataError
from tropha_cli.geometry.transforms import Pose2D

if TYPE_CHECKING:
    from tropha_cli.vision.camera import CameraModel

NS_PER_S = 1_000_000_000
PNG_COMPRESSION = 1  # cv2.IMWRITE_PNG_COMPRESSION: lossless at every level; 1 is the fast end

# The schema name of each message type, as ROS 2 writes it.
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TWIST = "geometry_msgs/msg/Twist"
BATTERY_STATE = "sensor_msgs/msg/BatteryState"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
DOCK_EVENT = "tropha_msgs/msg/DockEvent"
LOG = "rcl_interfaces/msg/Log"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
# rcl_interfaces/msg/Log levels
LOG_INFO, LOG_WARN, LOG_ERROR = 20, 30, 40
CHARGER_SAMPLE = "tropha_msgs/msg/ChargerSample"

# sensor_msgs/image_encodings names of the raw layouts tropha uses: (dtype, channels).
_RAW_ENCODINGS: dict[str, tuple[type, int]] = {
    "mono8": (np.uint8, 1),
    "mono16": (np.uint16, 1),
    "bgr8": (np.uint8, 3),
    "bgra8": (np.uint8, 4),
}
# ROS distortion model names by coefficient count (OpenCV order).
_DISTORTION_MODELS = {5: "plumb_bob", 8: "rational_polynomial"}


def header(t_ns: int, frame_id: str) -> dict[str, Any]:
    """A ``std_msgs/Header`` at ``t_ns`` (integer nanoseconds) in ``frame_id``."""
    sec, nanosec = divmod(int(t_ns), NS_PER_S)
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}


def stamp_ns(msg_header: Any) -> int:
    """The time of a decoded header, in integer nanoseconds."""
    return int(msg_header.stamp.sec) * NS_PER_S + int(msg_header.stamp.nanosec)


def compressed_image(image: np.ndarray, t_ns: int, frame_id: str) -> dict[str, Any]:
    """A PNG ``sensor_msgs/CompressedImage`` of ``image``.

    image: (H, W) grey or (H, W, 3) BGR, uint8 or uint16. PNG is lossless, so a replay sees
    exactly the pixels the live procedure saw.
    """
    import cv2

    pixels = _check_image(image)
    ok, encoded = cv2.imencode(".png", pixels, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION])
    if not ok:
        raise ValueError(f"OpenCV could not encode a {pixels.shape} {pixels.dtype} image as PNG")
    return {"header": header(t_ns, frame_id), "format": "png", "data": encoded.tobytes()}


def decode_compressed_image(msg: Any) -> np.ndarray:
    """The pixels of a decoded ``CompressedImage`` (PNG or JPEG): (H, W) grey or (H, W, 3) BGR."""
    from tropha_cli.logs import sensor_messages

    return sensor_messages.image_of(COMPRESSED_IMAGE, msg)


def raw_image(image: np.ndarray, t_ns: int, frame_id: str) -> dict[str, Any]:
    """An uncompressed ``sensor_msgs/Image``: mono8, mono16, bgr8 or bgra8 by shape and dtype."""
    pixels = _check_image(image)
    channels = 1 if pixels.ndim == 2 else pixels.shape[2]
    for name, (dtype, count) in _RAW_ENCODINGS.items():
        if pixels.dtype == dtype and channels == count:
            encoding = name
            break
    else:
        raise ValueError(f"no ROS image encoding for a {pixels.shape} {pixels.dtype} image")
    height, width = pixels.shape[:2]
    return {
        "header": header(t_ns, frame_id),
        "height": height,
        "width": width,
        "encoding": encoding,
        "is_bigendian": 0,
        "step": width * channels * pixels.dtype.itemsize,
        "data": np.ascontiguousarray(pixels).astype(pixels.dtype.newbyteorder("<")).tobytes(),
    }


def decode_raw_image(msg: Any) -> np.ndarray:
    """The pixels of a decoded ``sensor_msgs/Image``, in any encoding ``sensor_messages`` reads."""
    from tropha_cli.logs import sensor_messages

    return sensor_messages.image_of(IMAGE, msg)


def camera_info(camera: CameraModel, t_ns: int, frame_id: str) -> dict[str, Any]:
    """A ``sensor_msgs/CameraInfo`` of ``camera`` (plumb_bob or rational_polynomial).

    P is the optimal new camera matrix with alpha 0, as ROS camera_calibration writes it for a
    monocular camera (and as tropha's ROS camera files hold it).
    """
    import cv2

    dist = np.asarray(camera.dist_coeffs, dtype=np.float64)
    if dist.size == 0:
        dist = np.zeros(5)
    elif dist.size == 4:
        dist = np.append(dist, 0.0)  # plumb_bob always carries k3
    if dist.size not in _DISTORTION_MODELS:
        raise DataError(
            f"camera {camera.name or '(unnamed)'} has {dist.size} distortion coefficients: "
            "sensor_msgs/CameraInfo has no model for them",
            hint="calibrate with --model 5 or --model rational; the camera file itself is "
            "attached to the log unchanged",
        )
    k = np.asarray(camera.camera_matrix, dtype=np.float64)
    new_k, _roi = cv2.getOptimalNewCameraMatrix(k, dist, camera.image_size, 0.0)
    p = np.hstack([new_k, np.zeros((3, 1))])
    width, height = camera.image_size
    return {
        "header": header(t_ns, frame_id),
        "height": height,
        "width": width,
        "distortion_model": _DISTORTION_MODELS[dist.size],
        "d": [float(x) for x in dist],
        "k": [float(x) for x in k.reshape(-1)],
        "r": [float(x) for x in np.eye(3).reshape(-1)],
        "p": [float(x) for x in p.reshape(-1)],
        "binning_x": 0,
        "binning_y": 0,
        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
    }


def camera_model_from_info(msg: Any, name: str = "") -> CameraModel:
    """The intrinsics of a decoded ``CameraInfo`` (K and D; R and P are not needed to undistort)."""
    from tropha_cli.logs import sensor_messages

    return sensor_messages.camera_of(CAMERA_INFO, msg, name)


def quaternion_from_yaw(theta_rad: float) -> dict[str, float]:
    """The rotation by ``theta_rad`` about z as a ``geometry_msgs/Quaternion``."""
    return {"x": 0.0, "y": 0.0, "z": math.sin(theta_rad / 2), "w": math.cos(theta_rad / 2)}


def quaternion_from_matrix(rotation: np.ndarray) -> dict[str, float]:
    """A (3, 3) rotation matrix as a unit ``geometry_msgs/Quaternion`` with w >= 0."""
    m = np.asarray(rotation, dtype=np.float64)
    # Shepperd's method: divide by the largest of the four candidates, never by a small one.
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    candidates = [trace, m[0, 0], m[1, 1], m[2, 2]]
    i = int(np.argmax(candidates))
    if i == 0:
        s = 2.0 * math.sqrt(max(1.0 + trace, 0.0))
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif i == 1:
        s = 2.0 * math.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0))
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif i == 2:
        s = 2.0 * math.sqrt(max(1.0 - m[0, 0] + m[1, 1] - m[2, 2], 0.0))
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(max(1.0 - m[0, 0] - m[1, 1] + m[2, 2], 0.0))
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    norm = math.sqrt(sum(c * c for c in q))
    sign = -1.0 if q[3] < 0 else 1.0
    x, y, z, w = (sign * c / norm for c in q)
    return {"x": x, "y": y, "z": z, "w": w}


def matrix_from_quaternion(q: Any) -> np.ndarray:
    """The (3, 3) rotation matrix of a decoded ``geometry_msgs/Quaternion``."""
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n if n > 0 else 0.0
    return np.array(
        [
            [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
            [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
            [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)],
        ]
    )


def transform_stamped(
    parent_T_child: np.ndarray, t_ns: int, parent: str, child: str
) -> dict[str, Any]:
    """A ``geometry_msgs/TransformStamped`` from a (4, 4) transform mapping child into parent."""
    transform = np.asarray(parent_T_child, dtype=np.float64)
    if transform.shape != (4, 4):
        raise ValueError(f"parent_T_child must be (4, 4), got shape {transform.shape}")
    tx, ty, tz = (float(v) for v in transform[:3, 3])
    return {
        "header": header(t_ns, parent),
        "child_frame_id": child,
        "transform": {
            "translation": {"x": tx, "y": ty, "z": tz},
            "rotation": quaternion_from_matrix(transform[:3, :3]),
        },
    }


def tf_message(transforms: list[dict[str, Any]]) -> dict[str, Any]:
    """A ``tf2_msgs/TFMessage`` of ``transform_stamped`` dicts."""
    return {"transforms": list(transforms)}


def matrix_from_transform(msg: Any) -> np.ndarray:
    """The (4, 4) transform of a decoded ``geometry_msgs/TransformStamped`` (or ``Transform``)."""
    transform = getattr(msg, "transform", msg)
    out = np.eye(4)
    out[:3, :3] = matrix_from_quaternion(transform.rotation)
    t = transform.translation
    out[:3, 3] = [float(t.x), float(t.y), float(t.z)]
    return out


def odometry(
    pose: Pose2D,
    t_ns: int,
    *,
    linear_m_s: float = 0.0,
    angular_rad_s: float = 0.0,
    frame_id: str = "odom",
    child_frame_id: str = "base_link",
) -> dict[str, Any]:
    """A ``nav_msgs/Odometry`` of a floor pose in ``odom``, velocity in ``base_link``."""
    return {
        "header": header(t_ns, frame_id),
        "child_frame_id": child_frame_id,
        "pose": {"pose": _pose(pose), "covariance": [0.0] * 36},
        "twist": {"twist": twist(linear_m_s, angular_rad_s), "covariance": [0.0] * 36},
    }


def pose2d_from_pose(msg: Any) -> Pose2D:
    """The floor pose of a decoded ``Odometry``, ``PoseStamped`` or ``Pose`` (yaw from q)."""
    pose = msg
    while hasattr(pose, "pose"):  # Odometry.pose.pose, PoseStamped.pose
        pose = pose.pose
    q = pose.orientation
    yaw = math.atan2(
        2.0 * (float(q.w) * float(q.z) + float(q.x) * float(q.y)),
        1.0 - 2.0 * (float(q.y) ** 2 + float(q.z) ** 2),
    )
    return Pose2D(float(pose.position.x), float(pose.position.y), yaw)


def log_line(t_ns: int, level: int, name: str, text: str) -> dict[str, Any]:
    """An ``rcl_interfaces/Log`` line, as a ROS 2 node publishes it on /rosout."""
    sec, nanosec = divmod(int(t_ns), NS_PER_S)
    return {
        "stamp": {"sec": sec, "nanosec": nanosec}, "level": int(level), "name": name,
        "msg": text, "file": "", "function": "", "line": 0,
    }  # fmt: skip


def planar_transform_stamped(pose: Pose2D, t_ns: int, parent: str, child: str) -> dict[str, Any]:
    """A ``TransformStamped`` of a floor pose of ``child`` in ``parent``."""
    return transform_stamped(pose.to_transform(), t_ns, parent, child)


def move_markers(
    rotate1_rad: float, straight_m: float, rotate2_rad: float, t_ns: int, frame_id: str
) -> dict[str, Any]:
    """A ``visualization_msgs/MarkerArray`` of a planned rotate / straight / rotate move, from
    the robot where it stands (``frame_id``): the path as a line, the end pose as an arrow."""
    end = Pose2D(0.0, 0.0, rotate1_rad).compose(Pose2D(straight_m, 0.0, rotate2_rad))
    colour = {"r": 1.0, "g": 0.5, "b": 0.0, "a": 1.0}

    def marker(ident: int, kind: int, pose: Pose2D, scale: tuple[float, float, float], points):
        return {
            "header": header(t_ns, frame_id), "ns": "tropha/plan", "id": ident, "type": kind,
            "action": 0, "pose": _pose(pose),
            "scale": dict(zip("xyz", scale, strict=True)), "color": colour,
            "lifetime": {"sec": 0, "nanosec": 0}, "frame_locked": False,
            "points": [{"x": x, "y": y, "z": 0.0} for x, y in points], "colors": [],
            "texture_resource": "",
            "texture": {"header": header(0, ""), "format": "", "data": b""},
            "uv_coordinates": [], "text": "", "mesh_resource": "",
            "mesh_file": {"filename": "", "data": b""}, "mesh_use_embedded_materials": False,
        }  # fmt: skip

    path = marker(0, 4, Pose2D(), (0.01, 0.0, 0.0), [(0.0, 0.0), (end.x_m, end.y_m)])  # LINE_STRIP
    arrow = marker(1, 0, end, (0.15, 0.02, 0.02), [])  # ARROW, along its pose's x
    return {"markers": [path, arrow]}


def pose_stamped(pose: Pose2D, t_ns: int, frame_id: str = "map") -> dict[str, Any]:
    """A ``geometry_msgs/PoseStamped`` of a floor pose (ground truth in the simulated world)."""
    return {"header": header(t_ns, frame_id), "pose": _pose(pose)}


def twist(linear_m_s: float = 0.0, angular_rad_s: float = 0.0) -> dict[str, Any]:
    """A ``geometry_msgs/Twist`` of a planar base: forward speed and turn rate (REP 103)."""
    return {
        "linear": {"x": float(linear_m_s), "y": 0.0, "z": 0.0},
        "angular": {"x": 0.0, "y": 0.0, "z": float(angular_rad_s)},
    }


def battery_state(
    t_ns: int,
    current_a: float,
    voltage_v: float | None = None,
    *,
    charging: bool | None = None,
    share: float | None = None,
    frame_id: str = "charger",
) -> dict[str, Any]:
    """A ``sensor_msgs/BatteryState`` of one charger reading (receiver current, voltage, the
    battery's state of charge 0..1 as ``percentage``, which the message keeps on 0..1).

    Unmeasured values are NaN, as the message definition asks; the status says whether the
    charger is charging when that is known.
    """
    nan = float("nan")
    status = 0 if charging is None else (1 if charging else 3)  # UNKNOWN, CHARGING, NOT_CHARGING
    return {
        "header": header(t_ns, frame_id),
        "voltage": nan if voltage_v is None else float(voltage_v),
        "temperature": nan,
        "current": float(current_a),
        "charge": nan,
        "capacity": nan,
        "design_capacity": nan,
        "percentage": nan if share is None else float(share),
        "power_supply_status": status,
        "power_supply_health": 0,
        "power_supply_technology": 0,
        "present": True,
        "cell_voltage": [],
        "cell_temperature": [],
        "location": "",
        "serial_number": "",
    }


def dock_event(
    t_ns: int,
    phase: str,
    kind: str,
    *,
    step: int = 0,
    robot_type: str = "",
    viewpoint_deg: float | None = None,
    degree_of_belief: float | None = None,
    accepted: bool = False,
    command: str = "",
    rotate1_deg: float | None = None,
    straight_mm: float | None = None,
    rotate2_deg: float | None = None,
    linear_m_s: float | None = None,
    angular_rad_s: float | None = None,
    reason: str = "",
    offset_mm_deg: tuple[float, float, float] | None = None,
    failure_code: str = "",
    nav2_state: str = "",
    detail: Mapping[str, Any] | None = None,
    frame_id: str = "base_link",
) -> dict[str, Any]:
    """A ``tropha_msgs/DockEvent``: one step of the procedure (phase, estimate, decision).

    ``None`` becomes NaN (a value that does not apply); ``offset_mm_deg`` is the measured
    docking offset (x mm, y mm, theta deg) and sets ``offset_valid``; ``detail`` is any further
    JSON-serialisable data (the message keeps it as a JSON string).
    """
    offset = offset_mm_deg if offset_mm_deg is not None else (None, None, None)
    return {
        "header": header(t_ns, frame_id),
        "step": int(step),
        "phase": phase,
        "kind": kind,
        "robot_type": robot_type,
        "viewpoint_deg": _nan(viewpoint_deg),
        "degree_of_belief": _nan(degree_of_belief),
        "accepted": bool(accepted),
        "command": command,
        "rotate1_deg": _nan(rotate1_deg),
        "straight_mm": _nan(straight_mm),
        "rotate2_deg": _nan(rotate2_deg),
        "linear_m_s": _nan(linear_m_s),
        "angular_rad_s": _nan(angular_rad_s),
        "reason": reason,
        "offset_valid": offset_mm_deg is not None,
        "offset_x_mm": _nan(offset[0]),
        "offset_y_mm": _nan(offset[1]),
        "offset_theta_deg": _nan(offset[2]),
        "failure_code": failure_code,
        "nav2_state": nav2_state,  # Nav2 DockRobot's feedback state of a command ('' otherwise)
        "detail": json.dumps(dict(detail or {}), sort_keys=True, allow_nan=True),
    }


def dock_event_detail(msg: Any) -> dict[str, Any]:
    """The ``detail`` of a decoded ``DockEvent`` as a dict."""
    text = str(msg.detail)
    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise DataError(
            f"a DockEvent's detail is not JSON ({err.msg} at character {err.pos})",
            hint="the log was not written by tropha, or it is damaged",
        ) from err
    return value if isinstance(value, dict) else {"value": value}


def _pose(pose: Pose2D) -> dict[str, Any]:
    return {
        "position": {"x": float(pose.x_m), "y": float(pose.y_m), "z": 0.0},
        "orientation": quaternion_from_yaw(float(pose.theta_rad)),
    }


def _nan(value: float | None) -> float:
    return float("nan") if value is None else float(value)


def _check_image(image: np.ndarray) -> np.ndarray:
    pixels = np.asarray(image)
    if pixels.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"image must be uint8 or uint16, got {pixels.dtype}")
    if pixels.ndim == 3 and pixels.shape[2] == 1:
        pixels = pixels[:, :, 0]
    if pixels.ndim not in (2, 3) or (pixels.ndim == 3 and pixels.shape[2] not in (3, 4)):
        raise ValueError(f"image must be (H, W), (H, W, 3) or (H, W, 4), got {pixels.shape}")
    return pixels
