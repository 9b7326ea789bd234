"""Every message type tropha logs: built from tropha's values, written, read, decoded, equal."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tropha_cli.errors import DataError
from tropha_cli.geometry.transforms import Pose2D, make_transform, rpy_to_matrix
from tropha_cli.logs import messages as m
from tropha_cli.logs.mcap_log import LogReader, LogWriter
from tropha_cli.logs.schemas import SCHEMAS, SEPARATOR
from tropha_cli.vision.camera import CameraModel

T_NS = 1_700_000_123_456_789_012


def round_trip(tmp_path: Path, schema: str, message: dict[str, Any]) -> Any:
    """Write one message to a fresh log and read it back decoded."""
    path = tmp_path / "one.mcap"
    with LogWriter(path) as log:
        log.write("/x", schema, message, T_NS)
    with LogReader(path) as reader:
        (item,) = list(reader.messages())
    assert (item.topic, item.schema_name, item.log_time_ns) == ("/x", schema, T_NS)
    return item.message


def test_every_schema_is_the_type_then_its_dependencies_in_rosbag2_layout() -> None:
    for name, text in SCHEMAS.items():
        blocks = text.split(SEPARATOR + "\n")
        assert "MSG:" not in blocks[0], name  # the type's own definition comes first
        for block in blocks[1:]:
            first = block.splitlines()[0]
            assert first.startswith("MSG: ") and first.count("/") == 1, (name, first)
        used = {b.splitlines()[0][5:] for b in blocks[1:]}
        if "header" in blocks[0]:
            assert {"std_msgs/Header", "builtin_interfaces/Time"} <= used, name


def test_header_splits_nanoseconds_into_stamp(tmp_path: Path) -> None:
    msg = round_trip(tmp_path, m.POSE_STAMPED, m.pose_stamped(Pose2D(), T_NS, "map"))
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_700_000_123, 456_789_012)
    assert m.stamp_ns(msg.header) == T_NS and msg.header.frame_id == "map"


@pytest.mark.parametrize(
    ("shape", "dtype"), [((48, 64), np.uint8), ((48, 64, 3), np.uint8), ((30, 20), np.uint16)]
)
def test_png_compressed_image_is_lossless(tmp_path: Path, shape: tuple, dtype: type) -> None:
    rng = np.random.default_rng(1)
    image = rng.integers(0, np.iinfo(dtype).max, shape, dtype=dtype)
    msg = round_trip(tmp_path, m.COMPRESSED_IMAGE, m.compressed_image(image, T_NS, "cam"))
    assert msg.format == "png"
    back = m.decode_compressed_image(msg)
    assert back.dtype == image.dtype and np.array_equal(back, image)


def test_a_compressed_image_that_is_not_an_image_is_a_data_error() -> None:
    class Fake:
        format = "png"
        data = b"not a png"

    with pytest.raises(DataError, match="not an image"):
        m.decode_compressed_image(Fake())


@pytest.mark.parametrize(
    ("shape", "dtype", "encoding"),
    [((5, 7), np.uint8, "mono8"), ((5, 7, 3), np.uint8, "bgr8"), ((5, 7), np.uint16, "mono16")],
)
def test_raw_image_round_trip(tmp_path: Path, shape: tuple, dtype: type, encoding: str) -> None:
    image = np.random.default_rng(2).integers(0, 250, shape, dtype=dtype)
    msg = round_trip(tmp_path, m.IMAGE, m.raw_image(image, T_NS, "cam"))
    channels = shape[2] if len(shape) == 3 else 1
    assert msg.encoding == encoding and msg.step == shape[1] * channels * image.itemsize
    assert np.array_equal(m.decode_raw_image(msg), image)


def test_rgb8_images_of_other_writers_come_back_as_bgr(tmp_path: Path) -> None:
    bgr = np.random.default_rng(3).integers(0, 250, (4, 6, 3), dtype=np.uint8)
    message = m.raw_image(bgr[..., ::-1].copy(), T_NS, "cam")
    message["encoding"] = "rgb8"
    assert np.array_equal(m.decode_raw_image(round_trip(tmp_path, m.IMAGE, message)), bgr)


@pytest.mark.parametrize(
    ("dist", "model", "count"),
    [
        ([0.1, -0.05, 0.001, 0.002, 0.01], "plumb_bob", 5),
        ([0.1, -0.05, 0.001, 0.002], "plumb_bob", 5),
        ([], "plumb_bob", 5),
        ([0.1, -0.05, 0.001, 0.002, 0.01, 0.2, 0.01, 0.003], "rational_polynomial", 8),
    ],
)
def test_camera_info_from_camera_model(
    tmp_path: Path, dist: list[float], model: str, count: int
) -> None:
    camera = CameraModel(
        np.array([[520.0, 0, 319.5], [0, 515.0, 241.0], [0, 0, 1]]), np.array(dist), (640, 480)
    )
    msg = round_trip(tmp_path, m.CAMERA_INFO, m.camera_info(camera, T_NS, "camera_optical_frame"))
    assert (msg.width, msg.height, msg.distortion_model) == (640, 480, model)
    assert len(msg.d) == count and np.allclose(msg.d[: len(dist)], dist)
    assert np.allclose(np.reshape(msg.k, (3, 3)), camera.camera_matrix)
    assert np.allclose(np.reshape(msg.r, (3, 3)), np.eye(3))
    p = np.reshape(msg.p, (3, 4))
    assert np.allclose(p[:, 3], 0) and p[2, 2] == 1.0 and p[0, 0] > 0
    back = m.camera_model_from_info(msg)
    assert np.allclose(back.camera_matrix, camera.camera_matrix)
    assert back.image_size == (640, 480)


def test_camera_info_refuses_a_model_ros_cannot_name() -> None:
    camera = CameraModel.from_fov(64, 48, 50.0, np.zeros(12))
    with pytest.raises(DataError, match="12 distortion coefficients") as err:
        m.camera_info(camera, 0, "cam")
    assert err.value.hint


def test_odometry_of_a_floor_pose(tmp_path: Path) -> None:
    pose = Pose2D(1.25, -0.5, math.radians(170.0))
    msg = round_trip(
        tmp_path, m.ODOMETRY, m.odometry(pose, T_NS, linear_m_s=0.2, angular_rad_s=-0.3)
    )
    assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_link")
    back = m.pose2d_from_pose(msg)
    assert (back.x_m, back.y_m) == (1.25, -0.5)
    assert back.theta_rad == pytest.approx(pose.theta_rad, abs=1e-12)
    assert (msg.twist.twist.linear.x, msg.twist.twist.angular.z) == (0.2, -0.3)
    assert len(msg.pose.covariance) == 36


@pytest.mark.parametrize(
    "rpy",
    [(0, 0, 0), (0.1, -0.2, 0.3), (math.pi, 0, 0), (0, math.pi, 0), (0, 0, math.pi),
     (-math.pi / 2, 0, -math.pi / 2), (2.9, 1.4, -3.0)],
)  # fmt: skip
def test_tf_transform_of_a_matrix(tmp_path: Path, rpy: tuple[float, float, float]) -> None:
    transform = make_transform(rpy_to_matrix(*rpy), [0.12, -0.03, 0.25])
    stamped = m.transform_stamped(transform, T_NS, "base_link", "camera_link")
    msg = round_trip(tmp_path, m.TF_MESSAGE, m.tf_message([stamped, stamped]))
    assert len(msg.transforms) == 2
    first = msg.transforms[0]
    assert (first.header.frame_id, first.child_frame_id) == ("base_link", "camera_link")
    q = first.transform.rotation
    assert q.w >= 0 and math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0, abs_tol=1e-12)
    assert np.allclose(m.matrix_from_transform(first), transform, atol=1e-12)


def test_twist_velocity_command(tmp_path: Path) -> None:
    msg = round_trip(tmp_path, m.TWIST, m.twist(0.15, -0.4))
    assert (msg.linear.x, msg.linear.y, msg.angular.z) == (0.15, 0.0, -0.4)


def test_battery_state_of_a_charger_reading(tmp_path: Path) -> None:
    msg = round_trip(tmp_path, m.BATTERY_STATE, m.battery_state(T_NS, 0.75, 5.0, charging=True))
    assert msg.current == pytest.approx(0.75) and msg.voltage == pytest.approx(5.0)
    assert msg.power_supply_status == 1 and msg.present
    assert math.isnan(msg.percentage) and math.isnan(msg.temperature)
    unknown = m.battery_state(T_NS, 0.0)
    assert math.isnan(unknown["voltage"]) and unknown["power_supply_status"] == 0


def test_ground_truth_pose_stamped(tmp_path: Path) -> None:
    pose = Pose2D(-2.0, 3.5, -1.0)
    msg = round_trip(tmp_path, m.POSE_STAMPED, m.pose_stamped(pose, T_NS))
    back = m.pose2d_from_pose(msg)
    assert (back.x_m, back.y_m, round(back.theta_rad, 12)) == (-2.0, 3.5, -1.0)


def test_dock_event_keeps_every_field(tmp_path: Path) -> None:
    event = m.dock_event(
        T_NS, "align", "command", step=17, robot_type="R2", viewpoint_deg=225.0,
        degree_of_belief=2.4, accepted=True, command="move", rotate1_deg=-12.5,
        straight_mm=254.9, rotate2_deg=26.5, reason="offset beyond tolerance",
        offset_mm_deg=(-254.9, -128.3, -26.5), detail={"views": [135, 180], "moves": 1},
    )  # fmt: skip
    msg = round_trip(tmp_path, m.DOCK_EVENT, event)
    assert (msg.step, msg.phase, msg.kind, msg.robot_type) == (17, "align", "command", "R2")
    assert (msg.viewpoint_deg, msg.degree_of_belief, msg.accepted) == (225.0, 2.4, True)
    assert (msg.command, msg.rotate1_deg, msg.straight_mm, msg.rotate2_deg) == (
        "move", -12.5, 254.9, 26.5,
    )  # fmt: skip
    assert math.isnan(msg.linear_m_s) and math.isnan(msg.angular_rad_s)
    assert msg.offset_valid
    assert (msg.offset_x_mm, msg.offset_y_mm, msg.offset_theta_deg) == (-254.9, -128.3, -26.5)
    assert msg.reason == "offset beyond tolerance" and msg.failure_code == ""
    assert m.dock_event_detail(msg) == {"moves": 1, "views": [135, 180]}


def test_dock_event_without_estimate_or_offset(tmp_path: Path) -> None:
    msg = round_trip(
        tmp_path, m.DOCK_EVENT, m.dock_event(T_NS, "failed", "result", failure_code="timeout")
    )
    assert not msg.offset_valid and math.isnan(msg.offset_x_mm)
    assert math.isnan(msg.viewpoint_deg) and math.isnan(msg.degree_of_belief)
    assert msg.failure_code == "timeout" and m.dock_event_detail(msg) == {}


def test_dock_event_detail_that_is_not_json_is_a_data_error() -> None:
    class Fake:
        detail = "{oops"

    with pytest.raises(DataError, match="not JSON"):
        m.dock_event_detail(Fake())


def test_dock_event_definition_is_in_the_log_for_other_tools(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    path = tmp_path / "e.mcap"
    with LogWriter(path) as log:
        log.write("/dock/events", m.DOCK_EVENT, m.dock_event(0, "identify", "estimate"), 0)
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    (schema,) = summary.schemas.values()
    assert (schema.name, schema.encoding) == (m.DOCK_EVENT, "ros2msg")
    assert b"float64 degree_of_belief" in schema.data and b"string detail" in schema.data
    json.dumps(schema.data.decode())  # plain text
