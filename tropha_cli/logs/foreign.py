"""Images (and odometry) from any ROS 2 MCAP bag, for the procedure's perception.

A bag recorded by someone else has no tropha events: only its image stream is used, with the
camera model from its CameraInfo topic (or a camera file) and, if present, its odometry. Time
is the log time (when the recorder got each message); a header stamp that is far from it
(simulation time) is reported, since a reader must say which clock it follows.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from tropha_cli.errors import DataError
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.logs import messages
from tropha_cli.logs.mcap_log import LogReader
from tropha_cli.vision.camera import CameraModel

IMAGE_TYPES = ("sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/Image")
# Header stamps more than this from the log time are another clock (e.g. /clock sim time).
CLOCK_SKEW_NS = 10 * 1_000_000_000


@dataclass(frozen=True)
class BagImage:
    """One image of a bag: log time, header stamp, pixels, and the odometry last seen before it."""

    log_time_ns: int
    stamp_ns: int
    image: np.ndarray
    odometry: Pose2D | None


@dataclass(frozen=True)
class BagStreams:
    """Which topics of a bag carry the images, the camera model and the odometry."""

    image_topic: str
    camera_info_topic: str | None
    odom_topic: str | None


def choose_topics(
    reader: LogReader,
    image_topic: str | None,
    camera_info_topic: str | None,
    odom_topic: str | None,
) -> BagStreams:
    """The topics to read: the named ones, else the first of each type; DataError listing them."""
    topics = {t.name: t for t in reader.topics()}
    listing = ", ".join(f"{t.name} ({t.type}, {t.count})" for t in topics.values()) or "(none)"

    def pick(name: str | None, types: tuple[str, ...], option: str, required: bool) -> str | None:
        if name is not None:
            if name not in topics:
                raise DataError(f"{reader.path} has no topic {name}", hint=f"its topics: {listing}")
            if topics[name].type not in types:
                raise DataError(
                    f"{option} {name} is a {topics[name].type}, not a {' or '.join(types)}",
                    hint=f"its topics: {listing}",
                )
            return name
        found = [t.name for t in topics.values() if t.type in types and t.count > 0]
        if not found and required:
            raise DataError(
                f"{reader.path} has no {' or '.join(types)} topic with messages",
                hint=f"its topics: {listing}; name one with {option}",
            )
        return found[0] if found else None

    image = pick(image_topic, IMAGE_TYPES, "--image-topic", True)
    assert image is not None
    info = pick(camera_info_topic, ("sensor_msgs/msg/CameraInfo",), "--camera-info-topic", False)
    odom = pick(odom_topic, ("nav_msgs/msg/Odometry",), "--odom-topic", False)
    return BagStreams(image, info, odom)


def camera_of(reader: LogReader, streams: BagStreams) -> CameraModel | None:
    """The camera model of the bag's first CameraInfo message, if it has one."""
    if streams.camera_info_topic is None:
        return None
    for m in reader.messages([streams.camera_info_topic]):
        return messages.camera_model_from_info(m.message, streams.camera_info_topic)
    return None


def images(reader: LogReader, streams: BagStreams) -> Iterator[BagImage]:
    """The bag's images in log order, each with the latest odometry before it."""
    wanted = [streams.image_topic] + ([streams.odom_topic] if streams.odom_topic else [])
    odometry: Pose2D | None = None
    for m in reader.messages(wanted):
        if m.topic == streams.odom_topic:
            odometry = messages.pose2d_from_pose(m.message.pose.pose)
            continue
        if m.schema_name.endswith("CompressedImage"):
            pixels = messages.decode_compressed_image(m.message)
        else:
            pixels = messages.decode_raw_image(m.message)
        yield BagImage(m.log_time_ns, messages.stamp_ns(m.message.header), pixels, odometry)


def clock_note(first: BagImage) -> str:
    """Which clock the replay follows, and whether the header stamps use another one."""
    if abs(first.stamp_ns - first.log_time_ns) > CLOCK_SKEW_NS:
        return (
            "times are log times (when the recorder received each message); the header stamps "
            f"are another clock ({(first.stamp_ns - first.log_time_ns) / 1e9:+.0f} s off: "
            "simulation time?)"
        )
    return "times are log times (when the recorder received each message)"
