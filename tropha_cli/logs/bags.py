"""Open any robot log for reading, whoever recorded it.

| what | read by |
| --- | --- |
| an .mcap file (ROS 2 CDR with ros2msg or ros2idl schemas, protobuf, JSON) | ``LogReader`` |
| a rosbag2 bag folder (metadata.yaml; mcap or sqlite3 storage, split files, file or message compression) | rosbags' ``AnyReader`` |
| a single .db3 file (rosbag2's sqlite3 storage, Humble's default) | rosbags' ``AnyReader`` |
| a ROS 1 bag (.bag) | rosbags' ``AnyReader`` |

Both readers give the same ``topics()`` and ``messages()`` (``TopicInfo``, ``LogMessage``), with
ROS 2 type names (``sensor_msgs/msg/Image``; rosbags names ROS 1 types so too) and decoded
messages with attribute access.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, Protocol

from tropha_cli.errors import DataError
from tropha_cli.logs.mcap_log import LogMessage, LogReader, TopicInfo

ROSBAGS_SUFFIXES = (".bag", ".db3")
_HINT = "give an .mcap or .db3 file, a rosbag2 bag folder (with its metadata.yaml) or a ROS 1 .bag"


class BagReader(Protocol):
    """What the readers of every log format give."""

    path: Path

    def topics(self) -> list[TopicInfo]: ...

    def messages(
        self, topics: Iterable[str] | None = None, *, decode: bool = True
    ) -> Iterator[LogMessage]: ...

    def close(self) -> None: ...


def is_rosbag2_folder(path: Path) -> bool:
    return path.is_dir() and (path / "metadata.yaml").is_file()


def open_bag(path: Path | str) -> Any:
    """The reader of ``path`` (a context manager); DataError naming it when it is none of the
    formats above."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path} does not exist", hint=_HINT)
    if path.is_dir():
        if not is_rosbag2_folder(path):
            raise DataError(f"{path} is a folder without a rosbag2 metadata.yaml", hint=_HINT)
        return RosbagsReader(path)
    if path.suffix.lower() in ROSBAGS_SUFFIXES:
        return RosbagsReader(path)
    return LogReader(path)


class RosbagsReader:
    """A ROS 1 bag, a rosbag2 bag folder or a .db3 file, through rosbags' AnyReader."""

    def __init__(self, path: Path | str) -> None:
        from rosbags.highlevel import AnyReader

        self.path = Path(path)
        self._reader = AnyReader([self.path])
        try:
            self._reader.open()
        except Exception as err:  # rosbags' own errors: not a bag, damaged, unknown storage
            raise DataError(f"{self.path} cannot be read as a bag: {err}", hint=_HINT) from err

    def __enter__(self) -> RosbagsReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._reader.close()

    def topics(self) -> list[TopicInfo]:
        """Every topic, with its type and message count."""
        counts: dict[tuple[str, str], int] = defaultdict(int)
        for c in self._reader.connections:
            counts[(c.topic, c.msgtype)] += int(c.msgcount)
        return sorted(
            (TopicInfo(topic, kind, n, "cdr") for (topic, kind), n in counts.items()),
            key=lambda t: t.name,
        )

    def messages(
        self, topics: Iterable[str] | None = None, *, decode: bool = True
    ) -> Iterator[LogMessage]:
        """The messages of ``topics`` (default: all) in time order, decoded by rosbags."""
        connections = self._reader.connections
        if topics is not None:
            wanted = set(topics)
            missing = sorted(wanted - {c.topic for c in connections})
            if missing:
                known = sorted({c.topic for c in connections})
                raise DataError(
                    f"{self.path} has no topic {', '.join(missing)}",
                    hint=f"its topics: {', '.join(known) or '(none)'}",
                )
            connections = [c for c in connections if c.topic in wanted]
        if not connections:
            return
        for connection, t_ns, raw in self._reader.messages(connections=connections):
            payload: Any = raw
            if decode:
                try:
                    payload = self._reader.deserialize(raw, connection.msgtype)
                except Exception as err:  # the payload comes from the file
                    raise DataError(
                        f"topic {connection.topic} in {self.path}: the message at {t_ns} ns does "
                        f"not decode as {connection.msgtype} ({type(err).__name__}: {err})",
                        hint="the message is damaged, or its definition does not match it",
                    ) from err
            yield LogMessage(connection.topic, connection.msgtype, int(t_ns), int(t_ns), payload)
