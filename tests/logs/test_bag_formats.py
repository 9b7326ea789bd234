"""Every log format robot users record reaches the procedure's perception (issue: every log).

Each file is written by the library made for its format (``bag_writers``), and holds 8 views
of one COIL object that the COIL bank knows, none of them a bank view (the bank has 0, 45 ...
315 degrees; these are 20 degrees on from each). ``tropha dock --replay FILE --bank BANK`` must
name the object in at least 6 of the 8 frames, as it does for tropha's own MCAP.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from bag_writers import (
    write_foxglove_json,
    write_foxglove_protobuf,
    write_foxglove_ros2,
    write_ros2idl,
    write_rosbag1,
    write_rosbag2,
)
from cli_runner import run_main

OBJECT = "5"  # a COIL object; its bank views are obj5__0.png, obj5__45.png ...
UNSEEN_DEG = [20 + 45 * k for k in range(8)]


@pytest.fixture(scope="module")
def views(coil: Path) -> list[np.ndarray]:
    return [cv2.imread(str(coil / f"obj{OBJECT}__{a}.png"), cv2.IMREAD_COLOR) for a in UNSEEN_DEG]


def _rosbag2_db3_alone(path: Path, views: list[np.ndarray]) -> Path:
    folder = write_rosbag2(path.parent / "db3-bag", views, storage="sqlite3", kind="raw")
    return next(folder.glob("*.db3"))


FORMATS = {
    # name: (writer, what the file is)
    "rosbag2-mcap-compressed": lambda p, v: write_rosbag2(p / "bag", v, storage="mcap", kind="compressed"),
    "ros1-bag-compressed": lambda p, v: write_rosbag1(p / "run.bag", v),
    "rosbag2-sqlite3-raw-rgb8": lambda p, v: write_rosbag2(p / "bag", v, storage="sqlite3", kind="raw"),
    "db3-file-raw-rgb8": lambda p, v: _rosbag2_db3_alone(p / "x", v),
    "rosbag2-sqlite3-zstd-per-file": lambda p, v: write_rosbag2(
        p / "bag", v, storage="sqlite3", kind="compressed", compression="file"),
    "rosbag2-mcap-zstd-per-message": lambda p, v: write_rosbag2(
        p / "bag", v, storage="mcap", kind="raw", compression="message"),
    "mcap-foxglove-protobuf-png": lambda p, v: write_foxglove_protobuf(p / "fox.mcap", v),
    "mcap-foxglove-json-rgb8": lambda p, v: write_foxglove_json(p / "fox.mcap", v),
    "mcap-ros2idl": lambda p, v: write_ros2idl(p / "idl.mcap", v),
    "mcap-foxglove-ros2msg-bgr8": lambda p, v: write_foxglove_ros2(p / "fox.mcap", v),
}  # fmt: skip


def _replay(capsys, *args: str) -> tuple[int, str]:
    code, out, err = run_main(["dock", "--replay", *args], capsys)
    return code, out + err


@pytest.mark.parametrize("kind", list(FORMATS))
def test_each_format_names_the_object(
    kind: str, views: list[np.ndarray], coil_bank: Path, tmp_path: Path, capsys
) -> None:
    log = FORMATS[kind](tmp_path, views)
    code, out, err = run_main(
        ["dock", "--replay", str(log), "--bank", str(coil_bank), "--json"], capsys
    )
    assert code == 0, out + err
    report = json.loads(out)
    assert report["images"] == 8, report
    named = sum(1 for e in report["estimates"] if e["robot"] == OBJECT)
    assert named >= 6, [(e["robot"], e["view_deg"], e["inliers"]) for e in report["estimates"]]
    assert report["camera_info_topic"] is not None  # the camera model came from the file


def test_a_bag_with_two_image_streams_asks_which_and_lists_them(
    views: list[np.ndarray], coil_bank: Path, tmp_path: Path, capsys
) -> None:
    """Two image streams (compressed and raw) in one rosbag2 bag: --image-topic is needed, and
    the error lists each stream with its type and count; with it the replay runs."""
    from bag_writers import _ros_messages
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    bag = tmp_path / "two"
    with Writer(bag, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        for kind in ("compressed", "raw"):
            for topic, type_, msgs in _ros_messages(store, views[:2], kind)[:1]:
                connection = writer.add_connection(topic, type_, typestore=store)
                for t, msg in msgs:
                    writer.write(connection, t, store.serialize_cdr(msg, type_))
    code, out = _replay(capsys, str(bag), "--bank", str(coil_bank))
    assert code == 3 and "2 image streams" in out
    assert "/camera/image/compressed (sensor_msgs/msg/CompressedImage, 2)" in out
    assert "/camera/image_raw (sensor_msgs/msg/Image, 2)" in out
    code, out = _replay(
        capsys, str(bag), "--bank", str(coil_bank), "--image-topic", "/camera/image_raw",
        "--camera-file", str(_camera_file(tmp_path, views[0])),
    )  # fmt: skip
    assert code == 0, out


def _camera_file(folder: Path, view: np.ndarray) -> Path:
    from bag_writers import camera_k

    from tropha_cli.vision.camera import CameraModel
    from tropha_cli.vision.camera_file import save_camera_file

    h, w = view.shape[:2]
    camera = CameraModel(np.array(camera_k(w, h)).reshape(3, 3), np.zeros(5), (w, h))
    path = folder / "camera.yaml"
    save_camera_file(path, camera, "opencv")
    return path


def test_a_file_that_is_no_bag_is_one_clear_error(tmp_path: Path, coil_bank: Path, capsys) -> None:
    for name in ("x.bag", "x.db3"):
        (tmp_path / name).write_bytes(b"not a bag at all")
        code, out = _replay(capsys, str(tmp_path / name), "--bank", str(coil_bank))
        assert code == 3 and "cannot be read as a bag" in out and "Traceback" not in out


@pytest.mark.parametrize("motion", ["odom", "tf"])
def test_a_bag_with_odometry_is_fused_as_the_procedure_fuses_its_views(
    motion: str, views: list[np.ndarray], coil_bank: Path, tmp_path: Path, capsys
) -> None:
    """The robot goes round the object 45 degrees a view, keeping it in sight (its heading
    turns with it): Odometry, or only TF odom -> base_link. The grid filter fuses the frames:
    the object is accepted, its continuous viewpoint within 15 deg of the truth, and each fused
    frame says what the filter held then."""
    import math

    headings = [math.radians(a) for a in UNSEEN_DEG]
    bag = write_rosbag2(
        tmp_path / "orbit", views, storage="mcap", kind="compressed", headings_rad=headings,
        motion=motion,
    )  # fmt: skip
    code, out, err = run_main(
        ["dock", "--replay", str(bag), "--bank", str(coil_bank), "--json"], capsys
    )
    assert code == 0, out + err
    report = json.loads(out)
    assert report["odom_topic"] == ("/odom" if motion == "odom" else "/tf")
    fused = report["fused"]
    assert fused["accepted"] and fused["robot"] == OBJECT, fused
    at = next(e for e in report["estimates"] if e["t_s"] == fused["accepted_at_s"])
    truth = UNSEEN_DEG[report["estimates"].index(at)]
    error = abs((fused["view_est_deg"] - truth + 180) % 360 - 180)
    assert error <= 15.0, (fused, truth)
    assert all("fused" in e for e in report["estimates"] if e["recognised"])


def test_a_bag_without_odometry_has_no_fused_estimate(
    views: list[np.ndarray], coil_bank: Path, tmp_path: Path, capsys
) -> None:
    bag = write_rosbag2(tmp_path / "still", views, storage="mcap", kind="compressed")
    code, out, err = run_main(
        ["dock", "--replay", str(bag), "--bank", str(coil_bank), "--json"], capsys
    )
    assert code == 0 and json.loads(out)["fused"] is None
