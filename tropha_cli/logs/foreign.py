"""Images (and odometry) from any robot log (``logs/bags.py``), for the procedure's perception.

A bag recorded by someone else has no tropha events: only its image stream is used, with the
camera model from its CameraInfo (or foxglove CameraCalibration) topic, or a camera file, and,
if present, its odometry: nav_msgs/Odometry, else TF's odom -> base_link. Time is the log time
(when the recorder got each message); a header stamp that is far from it (simulation time) is
reported, since a reader must say which clock it follows.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from tropha_cli.errors import DataError
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.logs import sensor_messages as sm
from tropha_cli.logs.bags import BagReader
from tropha_cli.vision.camera import CameraModel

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
    types: dict[str, str]  # topic -> message type


def choose_topics(
    reader: BagReader,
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
        found = [t for t in topics.values() if t.type in types and t.count > 0]
        if not found and required:
            raise DataError(
                f"{reader.path} has no image topic with messages ({', '.join(types)})",
                hint=f"its topics: {listing}; name one with {option}",
            )
        if len(found) > 1 and required:
            raise DataError(
                f"{reader.path} has {len(found)} image streams: say which with {option}",
                hint="its image topics: "
                + ", ".join(f"{t.name} ({t.type}, {t.count})" for t in found),
            )
        return found[0].name if found else None

    image = pick(image_topic, sm.IMAGE_TYPES, "--image-topic", True)
    assert image is not None
    info = pick(camera_info_topic, sm.CAMERA_TYPES, "--camera-info-topic", False)
    odom = pick(odom_topic, sm.ODOMETRY_TYPES + sm.TF_TYPES, "--odom-topic", False)
    if odom_topic is None:  # Odometry first; TF only when a bag has no Odometry
        odometry = [t.name for t in topics.values() if t.type in sm.ODOMETRY_TYPES and t.count]
        odom = odometry[0] if odometry else odom
    return BagStreams(image, info, odom, {t.name: t.type for t in topics.values()})


def camera_of(reader: BagReader, streams: BagStreams) -> CameraModel | None:
    """The camera model of the bag's first camera message, if it has one."""
    topic = streams.camera_info_topic
    if topic is None:
        return None
    for m in reader.messages([topic]):
        return _named(topic, sm.camera_of, m.schema_name, m.message, topic)
    return None


def images(reader: BagReader, streams: BagStreams) -> Iterator[BagImage]:
    """The bag's images in log order, each with the latest odometry before it."""
    odom = streams.odom_topic
    wanted = [streams.image_topic] + ([odom] if odom else [])
    is_tf = odom is not None and streams.types.get(odom) in sm.TF_TYPES
    odometry: Pose2D | None = None
    for m in reader.messages(wanted):
        if m.topic == odom:
            pose = sm.base_in_odom(m.message) if is_tf else sm.odometry_of(m.message)
            odometry = pose if pose is not None else odometry
            continue
        pixels = _named(m.topic, sm.image_of, m.schema_name, m.message)
        stamp = sm.stamp_ns(m.schema_name, m.message)
        yield BagImage(m.log_time_ns, m.log_time_ns if stamp is None else stamp, pixels, odometry)


def _named(topic: str, read: Any, *args: Any) -> Any:
    """``read(*args)``, its DataError naming the topic it came from."""
    try:
        return read(*args)
    except DataError as err:
        raise DataError(f"topic {topic}: {err.message}", hint=err.hint) from None


def clock_note(first: BagImage) -> str:
    """Which clock the replay follows, and whether the header stamps use another one."""
    if abs(first.stamp_ns - first.log_time_ns) > CLOCK_SKEW_NS:
        return (
            "times are log times (when the recorder received each message); the header stamps "
            f"are another clock ({(first.stamp_ns - first.log_time_ns) / 1e9:+.0f} s off: "
            "simulation time?)"
        )
    return "times are log times (when the recorder received each message)"
