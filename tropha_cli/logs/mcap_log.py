"""The one ROS 2 MCAP writer and reader of tropha (ROS 2 profile, CDR messages, ros2msg schemas).

``LogWriter`` writes chunked, compressed MCAP with the summary and indexes, so that Foxglove,
``ros2 bag info`` and any MCAP reader open the file and can seek in it. Messages are encoded by
rosbags' CDR serialiser (``logs/cdr.py``) and decoded by mcap_ros2's ``DecoderFactory``, both
public APIs; the channels carry rosbag2's QoS metadata, which mcap_ros2's own writer does not
write (``ros2 bag play`` needs it to latch /tf_static). A chunk is closed and
flushed to the OS once it spans ``chunk_span_ns`` of log time (1 s by default), so a process
killed with ``kill -9`` loses at most about that much of its run.

``LogReader`` reads what real bags are: uncompressed (rosbag2's default), zstd or lz4 chunks;
channels without messages; an empty profile with CDR channels; files without a summary, or
truncated ones (read up to the damage, and ``damage`` says where). What it cannot decode (a
``ros2idl`` schema, a message encoding other than CDR) is a DataError naming the topic, and a
file that is not MCAP is a DataError naming the file.
"""

from __future__ import annotations

import contextlib
import functools
import heapq
import io
import re
import struct
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Literal, NamedTuple

from tropha_cli import __version__
from tropha_cli.errors import DataError
from tropha_cli.logs.cdr import CdrEncoder
from tropha_cli.logs.schemas import SCHEMAS

Compression = Literal["zstd", "lz4", "none"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
CHUNK_SPAN_NS = 1_000_000_000  # at most about one second of a run is lost to a kill -9
CHUNK_SIZE = 4 * 1024 * 1024  # bytes; the span closes chunks first at tropha's data rates
LATCHED_TOPICS = ("/tf_static",)

# rosbag2's offered_qos_profiles channel metadata (the YAML rosbag2 writes, rmw enum values:
# reliability 1 = reliable; durability 1 = transient_local, 2 = volatile; history 3 = unknown,
# as rosbag2 records offered profiles; liveliness 1 = automatic). `ros2 bag play` republishes a
# transient_local topic latched, which /tf_static needs.
_INFINITE = "    sec: 9223372036\n    nsec: 854775807"
_QOS_YAML = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: {durability}\n"
    f"  deadline:\n{_INFINITE}\n  lifespan:\n{_INFINITE}\n  liveliness: 1\n"
    f"  liveliness_lease_duration:\n{_INFINITE}\n  avoid_ros_namespace_conventions: false"
)
TRANSIENT_LOCAL_QOS = _QOS_YAML.format(durability=1)
VOLATILE_QOS = _QOS_YAML.format(durability=2)

_HINT_NOT_MCAP = "give an MCAP file (a ROS 2 bag recorded with the mcap storage, or a tropha log)"


@dataclass(frozen=True)
class TopicInfo:
    """One channel of a log: topic name, schema (message type) name, message count."""

    name: str
    type: str
    count: int
    message_encoding: str = "cdr"


class LogMessage(NamedTuple):
    """One message: topic, schema name, log and publish time (ns), the decoded message."""

    topic: str
    schema_name: str
    log_time_ns: int
    publish_time_ns: int
    message: Any


@dataclass(frozen=True)
class LogAttachment:
    """A file attached to the log (bank, dock reference, camera file, settings)."""

    name: str
    media_type: str
    data: bytes
    log_time_ns: int = 0
    create_time_ns: int = 0


class LogWriter:
    """Writes one ROS 2 MCAP log; use as a context manager (the summary is written on exit).

    Args:
        path: the file to write (replaced if it exists).
        metadata: written at once as the metadata record ``tropha``.
        compression: chunk compression: ``zstd`` (default), ``lz4`` or ``none``.
        chunk_span_ns: close a chunk once it spans this much log time (bounds a crash's loss).
        chunk_size: close a chunk once it holds this many bytes (bounds memory).
        latched_topics: topics recorded as transient_local (latched), as rosbag2 does.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        metadata: Mapping[str, str] | None = None,
        compression: Compression = "zstd",
        chunk_span_ns: int = CHUNK_SPAN_NS,
        chunk_size: int = CHUNK_SIZE,
        latched_topics: Iterable[str] = LATCHED_TOPICS,
    ) -> None:
        from mcap.writer import CompressionType, Writer

        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
        kinds["none"] = CompressionType.NONE
        if compression not in kinds:
            raise ValueError(f"compression must be zstd, lz4 or none, not {compression!r}")
        self.path = Path(path)
        try:
            self._stream: BinaryIO = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as err:
            raise DataError(
                f"cannot write the log {self.path}: {err.strerror or err}",
                hint="choose a folder that exists and is writable",
            ) from err
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=kinds[compression])
        if not hasattr(self._writer, "flush"):  # pragma: no cover - mcap < 1.6
            raise RuntimeError("tropha's logs need mcap >= 1.6 (Writer.flush)")
        self._chunk_span_ns = int(chunk_span_ns)
        self._latched = set(latched_topics)
        self._cdr = CdrEncoder()  # rosbags' CDR serialiser (mcap_ros2's writer has no QoS)
        self._schemas: dict[str, tuple[int, Any]] = {}  # name -> (schema id, encoder)
        self._channels: dict[str, tuple[int, str]] = {}  # topic -> (channel id, schema name)
        self._sequence: dict[int, int] = {}
        self._chunk_start_ns: int | None = None
        self._closed = False
        with self._io():
            self._writer.start(profile="ros2", library=f"tropha {__version__}")
            self._sync()  # the header is on disk at once: even an early kill leaves an MCAP file
        if metadata:
            self.add_metadata("tropha", metadata)

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def register_schema(self, name: str, text: str) -> None:
        """Add a ``ros2msg`` schema for ``name`` beyond the built-in ones of ``SCHEMAS``."""
        self._schema(name, text)

    def declare(self, topic: str, schema_name: str) -> None:
        """Add ``topic`` before its first message, so that the summary lists it even if empty."""
        self._channel(topic, schema_name)

    def write(
        self,
        topic: str,
        schema_name: str,
        message: Mapping[str, Any],
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Encode ``message`` (a dict of the type's fields) as CDR and add it to ``topic``."""
        channel_id = self._channel(topic, schema_name)
        encoder = self._schemas[schema_name][1]
        try:
            data = encoder(message)
        except (
            TypeError,
            ValueError,
            KeyError,
            AttributeError,
            OverflowError,
            struct.error,
        ) as err:
            raise ValueError(f"cannot encode a {schema_name} for {topic}: {err}") from err
        log_time = int(log_time_ns)
        publish_time = log_time if publish_time_ns is None else int(publish_time_ns)
        sequence = self._sequence[channel_id]
        self._sequence[channel_id] = sequence + 1
        with self._io():
            self._writer.add_message(
                channel_id, log_time=log_time, data=data, publish_time=publish_time,
                sequence=sequence,
            )  # fmt: skip
            self._after_message(log_time)

    def write_encoded(
        self,
        topic: str,
        schema_name: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Add an already CDR-encoded message (a copy of another log's) to ``topic``."""
        channel_id = self._channel(topic, schema_name)
        log_time = int(log_time_ns)
        publish_time = log_time if publish_time_ns is None else int(publish_time_ns)
        sequence = self._sequence[channel_id]
        self._sequence[channel_id] = sequence + 1
        self._writer.add_message(
            channel_id, log_time=log_time, data=bytes(data), publish_time=publish_time,
            sequence=sequence,
        )  # fmt: skip
        self._after_message(log_time)

    def attach(
        self, name: str, data: bytes, media_type: str = "application/octet-stream",
        *, log_time_ns: int = 0, create_time_ns: int = 0,
    ) -> None:  # fmt: skip
        """Attach a file (the run's bank, dock references, camera file, settings)."""
        with self._io():
            self._writer.add_attachment(
                create_time=int(create_time_ns), log_time=int(log_time_ns), name=name,
                media_type=media_type, data=bytes(data),
            )  # fmt: skip
            self._sync()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Add a metadata record: string keys and values (e.g. the run's settings and hashes)."""
        values = {str(k): str(v) for k, v in data.items()}
        with self._io():
            self._writer.add_metadata(name, values)
            self._sync()

    def flush(self) -> None:
        """Close the chunk in progress and hand everything written so far to the OS."""
        with self._io():
            self._writer.flush()
            self._chunk_start_ns = None
            self._sync()

    def close(self) -> None:
        """Write the last chunk, the summary and the footer, and close the file."""
        if self._closed:
            return
        self._closed = True
        try:
            with self._io():
                self._writer.finish()
        finally:
            self._stream.close()

    @contextlib.contextmanager
    def _io(self) -> Iterator[None]:
        """Turn a failed write (disk full, file gone) into an error naming the log."""
        if self._stream.closed:
            raise ValueError(f"the log {self.path} is closed")
        try:
            yield
        except OSError as err:
            raise DataError(
                f"cannot write the log {self.path}: {err.strerror or err}",
                hint="free space on the disk, or write the log to another folder",
            ) from err

    def _after_message(self, log_time: int) -> None:
        if self._stream.tell() != self._written:
            # The writer closed a full chunk by size: hand it to the OS now, start a new span.
            self._chunk_start_ns = None
            self._sync()
            return
        if self._chunk_start_ns is None:
            self._chunk_start_ns = log_time
        elif log_time - self._chunk_start_ns >= self._chunk_span_ns:
            self.flush()

    def _sync(self) -> None:
        self._stream.flush()
        self._written = self._stream.tell()

    def _schema(self, name: str, text: str) -> tuple[int, Any]:
        if name in self._schemas:
            return self._schemas[name]
        self._cdr.register(name, text)  # ValueError when the text does not define it
        schema_id = self._writer.register_schema(name, "ros2msg", text.encode())
        self._schemas[name] = (schema_id, functools.partial(self._cdr.encode, name))
        return self._schemas[name]

    def _channel(self, topic: str, schema_name: str) -> int:
        known = self._channels.get(topic)
        if known is not None:
            if known[1] != schema_name:
                raise ValueError(f"topic {topic} carries {known[1]}, not {schema_name}")
            return known[0]
        if schema_name not in self._schemas:
            if schema_name not in SCHEMAS:
                raise ValueError(
                    f"no schema for {schema_name}: use one of {', '.join(SCHEMAS)} or "
                    "register_schema() first"
                )
            self._schema(schema_name, SCHEMAS[schema_name])
        qos = TRANSIENT_LOCAL_QOS if topic in self._latched else VOLATILE_QOS
        channel_id = self._writer.register_channel(
            topic=topic,
            message_encoding="cdr",
            schema_id=self._schemas[schema_name][0],
            metadata={"offered_qos_profiles": qos},
        )
        self._channels[topic] = (channel_id, schema_name)
        self._sequence[channel_id] = 0
        return channel_id


def bag_files(path: Path | str) -> list[Path]:
    """The MCAP files of a log: the file itself, or a rosbag2 bag folder's files in order.

    A bag folder's order is its ``metadata.yaml``'s ``relative_file_paths`` (rosbag2 splits a
    recording into ``NAME_0.mcap``, ``NAME_1.mcap`` ...); without one, the ``*.mcap`` files
    sorted by their trailing number.
    """
    path = Path(path)
    if not path.is_dir():
        return [path]
    metadata = path / "metadata.yaml"
    if metadata.is_file():
        names = _relative_file_paths(metadata.read_text(encoding="utf-8", errors="replace"))
        files = [path / name for name in names if name.endswith(".mcap")]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise DataError(
                f"the bag {path} lists files that are not there: {', '.join(missing)}",
                hint="copy the whole bag folder, or give the files that are there one by one",
            )
        if files:
            return files
    files = sorted(path.glob("*.mcap"), key=_split_index)
    if not files:
        raise DataError(
            f"{path} is a folder without MCAP files",
            hint="give an .mcap file, or a rosbag2 bag folder recorded with the mcap storage",
        )
    return files


def _relative_file_paths(text: str) -> list[str]:
    """The ``relative_file_paths`` list of a rosbag2 metadata.yaml (no YAML library needed)."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.strip() == "relative_file_paths:":
            names = []
            for item in lines[i + 1 :]:
                match = re.match(r"^\s*- (.+?)\s*$", item)
                if match is None:
                    break
                names.append(match[1].strip("'\""))
            return names
    return []


def _split_index(path: Path) -> tuple[str, int]:
    match = re.match(r"^(.*?)(\d+)$", path.stem)
    return (match[1], int(match[2])) if match else (path.stem, -1)


class LogReader:
    """Reads a ROS 2 MCAP file: topics, messages in log-time order, attachments, metadata.

    ``damage`` is None for an intact file, else where and how the file ends early (a kill, a
    truncated copy); everything before the damage is read.
    """

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise DataError(
                f"{self.path} is a folder, not an MCAP file",
                hint="give one of its .mcap files; a rosbag2 bag folder's files are read one "
                "after another",
            )
        try:
            self._stream: BinaryIO = open(self.path, "rb")  # noqa: SIM115 - closed in close()
        except OSError as err:
            raise DataError(
                f"cannot read the log {self.path}: {err.strerror or err}",
                hint="check the path",
            ) from err
        try:
            self._open()
        except BaseException:
            self._stream.close()
            raise

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the file."""
        self._stream.close()

    @property
    def profile(self) -> str:
        """The header's profile (``ros2`` for ROS 2 bags; may be empty)."""
        return self._profile

    @property
    def library(self) -> str:
        """The header's writer library."""
        return self._library

    @property
    def indexed(self) -> bool:
        """Whether the file has a summary with chunk indexes (seekable without a full scan)."""
        return self._summary is not None

    def topics(self) -> list[TopicInfo]:
        """Every channel (also those without messages), by topic name."""
        counts = self._counts()
        out = []
        for channel in self._channels.values():
            schema = self._schemas.get(channel.schema_id)
            out.append(
                TopicInfo(
                    channel.topic,
                    schema.name if schema is not None else "",
                    counts.get(channel.id, 0),
                    channel.message_encoding,
                )
            )
        return sorted(out, key=lambda t: t.name)

    def time_range_ns(self) -> tuple[int, int] | None:
        """The log times of the first and last message, or None without messages."""
        stats = self._summary.statistics if self._summary is not None else None
        if stats is not None and stats.message_count:
            return stats.message_start_time, stats.message_end_time
        if self._summary is None:
            return self._scan_times
        times = [m.log_time for _c, m in self._raw_messages(None)]
        return (min(times), max(times)) if times else None

    def messages(
        self, topics: Iterable[str] | None = None, *, decode: bool = True
    ) -> Iterator[LogMessage]:
        """The messages of ``topics`` (default: all) in log-time order, decoded.

        With ``decode=False`` the message is the raw payload (bytes), whatever its encoding.
        Raises DataError before the first message if a wanted topic cannot be decoded, or if
        a named topic is not in the log.
        """
        wanted = None if topics is None else set(topics)
        if wanted is not None:
            known = {c.topic for c in self._channels.values()}
            missing = sorted(wanted - known)
            if missing:
                raise DataError(
                    f"{self.path} has no topic {', '.join(missing)}",
                    hint=f"its topics: {', '.join(sorted(known)) or '(none)'}",
                )
        decoders: dict[int, Any] = {}
        if decode:
            counts = self._counts()
            for channel in self._channels.values():
                # A channel without messages needs no decoder, whatever its encoding.
                if (wanted is None or channel.topic in wanted) and counts.get(channel.id):
                    decoders[channel.id] = self._decoder(channel)
        for channel, message in self._raw_messages(wanted):
            schema = self._schemas.get(channel.schema_id)
            name = schema.name if schema is not None else ""
            payload: Any = message.data
            if decode:
                payload = self._decode(decoders[channel.id], channel, message)
            yield LogMessage(channel.topic, name, message.log_time, message.publish_time, payload)

    def attachments(self) -> list[LogAttachment]:
        """The attached files, in file order."""
        if self._summary is None:
            found = [self._reread(span)[0] for span in self._scan_attachments]
            return [
                LogAttachment(a.name, a.media_type, bytes(a.data), a.log_time, a.create_time)
                for a in found
            ]

        try:
            found = list(self._seeking.iter_attachments())
        except Exception as err:  # anything the file's bytes make mcap, zstd or lz4 raise
            raise self._corrupt(err) from err
        return [
            LogAttachment(a.name, a.media_type, bytes(a.data), a.log_time, a.create_time)
            for a in found
        ]

    def attachment(self, name: str) -> LogAttachment:
        """The attachment called ``name``; DataError if the log has none by that name."""
        found = self.attachments()
        for item in found:
            if item.name == name:
                return item
        names = ", ".join(a.name for a in found) or "(none)"
        raise DataError(
            f"{self.path} has no attachment {name!r}",
            hint=f"its attachments: {names}; the log was written without it",
        )

    def metadata(self) -> dict[str, dict[str, str]]:
        """The metadata records by name (records of one name are merged, later ones win)."""
        records = self._scan_metadata
        if self._summary is not None:
            try:
                records = [(m.name, m.metadata) for m in self._seeking.iter_metadata()]
            except Exception as err:  # anything the file's bytes make mcap, zstd or lz4 raise
                raise self._corrupt(err) from err
        out: dict[str, dict[str, str]] = {}
        for name, values in records:
            out.setdefault(name, {}).update(values)
        return out

    # -- opening ---------------------------------------------------------------------------

    def _open(self) -> None:
        head = self._stream.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            what = "is empty" if not head else "does not start with the MCAP magic"
            raise DataError(f"{self.path} is not an MCAP file: it {what}", hint=_HINT_NOT_MCAP)
        self.damage: str | None = None
        self._profile = ""
        self._library = ""
        self._schemas: dict[int, Any] = {}
        self._channels: dict[int, Any] = {}
        self._scan_counts: dict[int, int] = {}
        self._scan_total = 0
        self._scan_times: tuple[int, int] | None = None
        # Where the scan found messages (chunks, or messages outside chunks) and attachments:
        # read again on demand, so that a large file without summary is not held in memory.
        self._scan_spans: list[_Span] = []
        self._scan_attachments: list[_Span] = []
        self._scan_metadata: list[tuple[str, dict[str, str]]] = []
        self._summary = self._read_summary()
        if self._summary is None:
            self._scan()
            return
        header = self._read_header()
        self._profile, self._library = header.profile, header.library
        self._schemas = dict(self._summary.schemas)
        self._channels = dict(self._summary.channels)

    def _read_header(self) -> Any:

        try:
            return self._seeking.get_header()
        except Exception as err:  # anything the file's bytes make mcap, zstd or lz4 raise
            raise self._corrupt(err) from err

    def _read_summary(self) -> Any:
        """The summary if the file has an intact one with chunk indexes, else None (scan)."""
        from mcap.reader import SeekingReader

        size = self._stream.seek(0, io.SEEK_END)
        self._size = size
        try:
            self._stream.seek(size - len(MCAP_MAGIC))
            if self._stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                return None
            self._stream.seek(0)
            self._seeking = SeekingReader(self._stream, validate_crcs=True)
            summary = self._seeking.get_summary()
        except Exception:  # anything the file's bytes make mcap raise
            return None  # a damaged end: the scan reads what comes before it
        if summary is None or not summary.chunk_indexes or not summary.channels:
            return None  # unchunked, or no index or channels: only a scan finds the messages
        for index in summary.chunk_indexes:
            if index.chunk_start_offset + index.chunk_length > size:
                return None
        return summary

    def _scan(self) -> None:
        """Read the file record by record up to its end or its first damage."""
        from mcap.data_stream import ReadDataStream
        from mcap.records import (
            Attachment,
            Channel,
            Chunk,
            Footer,
            Header,
            Message,
            Metadata,
            Schema,
        )
        from mcap.stream_reader import breakup_chunk

        parsers: dict[int, Any] = {
            0x01: Header,
            0x02: Footer,
            0x03: Schema,
            0x04: Channel,
            0x06: Chunk,
        }
        parsers.update({0x09: Attachment, 0x0C: Metadata})
        stream = self._stream
        offset = stream.seek(len(MCAP_MAGIC))
        footer_seen = False
        while True:
            prefix = stream.read(9)
            if not prefix:
                break
            if len(prefix) < 9:
                self._damaged(offset, "truncated")
                return
            opcode, length = struct.unpack("<BQ", prefix)
            if offset + 9 + length > self._size:
                self._damaged(offset, "truncated")
                self.damage = (
                    f"{self.damage} (its {_record_name(opcode)} record has "
                    f"{self._size - offset - 9} of {length} bytes)"
                )
                return
            body = stream.read(length)
            try:
                if opcode == 0x05:  # Message, outside chunks in an unchunked file
                    records: list[Any] = [Message.read(ReadDataStream(io.BytesIO(body)), length)]
                elif opcode in parsers:
                    record = parsers[opcode].read(ReadDataStream(io.BytesIO(body)))
                    records = breakup_chunk(record, True) if opcode == 0x06 else [record]
                else:
                    records = []  # indexes, statistics, summary offsets, unknown records
            except Exception as err:  # anything the file's bytes make mcap, zstd or lz4 raise
                self._damaged(offset, f"corrupt ({type(err).__name__})")
                self.damage = f"{self.damage} (its {_record_name(opcode)} record: {err})"
                return
            before = self._scan_total
            for record in records:
                self._take(record)
            if opcode in (0x05, 0x06) and self._scan_total > before:
                times = [r.log_time for r in records if isinstance(r, Message)]
                self._scan_spans.append(_Span(min(times), max(times), offset, length))
            elif opcode == 0x09:
                self._scan_attachments.append(_Span(0, 0, offset, length))
            if opcode == 0x02:
                footer_seen = True
                break
            offset += 9 + length
        if not footer_seen:
            self._damaged(offset, "truncated")
            self.damage = f"{self.damage} (no footer: the writer did not finish)"

    def _take(self, record: Any) -> None:
        from mcap.records import Channel, Header, Message, Metadata, Schema

        if isinstance(record, Header):
            self._profile, self._library = record.profile, record.library
        elif isinstance(record, Schema):
            self._schemas[record.id] = record
        elif isinstance(record, Channel):
            self._channels[record.id] = record
        elif isinstance(record, Message):
            if record.channel_id in self._channels:
                self._scan_counts[record.channel_id] = (
                    self._scan_counts.get(record.channel_id, 0) + 1
                )
                self._scan_total += 1
                t = record.log_time
                low, high = self._scan_times or (t, t)
                self._scan_times = (min(low, t), max(high, t))
        elif isinstance(record, Metadata):
            self._scan_metadata.append((record.name, dict(record.metadata)))

    def _damaged(self, offset: int, how: str) -> None:
        count = self._scan_total
        self.damage = f"{how} at byte {offset} after {count} message{'s' * (count != 1)}"

    def _corrupt(self, err: BaseException) -> DataError:
        return DataError(
            f"{self.path} is damaged: {err}",
            hint="the file was changed after it was written; a copy of the original may help",
        )

    # -- messages --------------------------------------------------------------------------

    def _counts(self) -> dict[int, int]:
        if self._summary is None:
            return dict(self._scan_counts)
        stats = self._summary.statistics
        counts = dict(stats.channel_message_counts) if stats is not None else {}
        # A channel without messages has no entry in the statistics (and some writers write
        # none at all): count those from the chunks that hold them (none, for an empty one).
        unknown = {c.topic for i, c in self._channels.items() if i not in counts}
        if unknown:
            for channel, _message in self._raw_messages(unknown):
                counts[channel.id] = counts.get(channel.id, 0) + 1
        return counts

    def _raw_messages(self, topics: set[str] | None) -> Iterator[tuple[Any, Any]]:
        if self._summary is None:
            yield from self._scanned_messages(topics)
            return

        try:
            for _schema, channel, message in self._seeking.iter_messages(
                topics=None if topics is None else sorted(topics), log_time_order=True
            ):
                yield channel, message
        except Exception as err:  # anything the file's bytes make mcap, zstd or lz4 raise
            raise self._corrupt(err) from err

    def _scanned_messages(self, topics: set[str] | None) -> Iterator[tuple[Any, Any]]:
        """The scanned file's messages in log-time order, holding only overlapping chunks.

        A message not loaded yet is no earlier than its chunk's first message, so the earliest
        loaded one can go as soon as every chunk starting before it is loaded.
        """
        from mcap.records import Message

        spans = sorted(self._scan_spans, key=lambda span: span.start_ns)  # stable: file order
        heap: list[tuple[int, int, Any, Any]] = []
        order = 0  # file order breaks ties, and keeps the records out of the comparison
        i = 0
        while i < len(spans) or heap:
            while i < len(spans) and (not heap or spans[i].start_ns <= heap[0][0]):
                for record in self._reread(spans[i]):
                    channel = self._channels.get(getattr(record, "channel_id", -1))
                    if isinstance(record, Message) and channel is not None:
                        if topics is None or channel.topic in topics:
                            heapq.heappush(heap, (record.log_time, order, channel, record))
                            order += 1
                i += 1
            if heap:
                _t, _order, channel, message = heapq.heappop(heap)
                yield channel, message

    def _reread(self, span: _Span) -> list[Any]:
        """The records of a record the scan found: a chunk's records, or the record itself."""
        from mcap.data_stream import ReadDataStream
        from mcap.records import Attachment, Chunk, Message
        from mcap.stream_reader import breakup_chunk

        try:
            self._stream.seek(span.offset)
            data = self._stream.read(9 + span.length)
            body = ReadDataStream(io.BytesIO(data[9:]))
            if data[0] == 0x06:
                return breakup_chunk(Chunk.read(body), True)
            if data[0] == 0x05:
                return [Message.read(body, span.length)]
            return [Attachment.read(body)]
        except Exception as err:  # the file changed since it was opened
            raise self._corrupt(err) from err

    def _decoder(self, channel: Any) -> Any:
        """The decoder of a channel's messages, by its encoding and schema: CDR with ros2msg
        (mcap_ros2's DecoderFactory) or ros2idl (rosbags' type store), protobuf
        (mcap-protobuf-support's DecoderFactory), JSON; DataError naming the topic otherwise."""
        schema = self._schemas.get(channel.schema_id)
        where = f"topic {channel.topic} in {self.path}"
        encoding = channel.message_encoding
        if encoding == "json":
            return _json_message
        if encoding not in ("cdr", "protobuf"):
            raise DataError(
                f"{where} has message encoding {encoding!r}: tropha reads CDR (ROS 2), "
                "protobuf and JSON messages",
                hint="leave this topic out (choose the topics to read), or convert the bag",
            )
        if schema is None:
            raise DataError(
                f"{where} has no schema, so its {encoding} messages cannot be decoded",
                hint="record the bag with a writer that stores message definitions",
            )
        try:
            # The vendored parsers print their complaints to stderr before raising.
            with contextlib.redirect_stderr(io.StringIO()):
                return _schema_decoder(encoding, schema, where)
        except DataError:
            raise
        except Exception as err:  # the schema comes from the file: any parser error
            defined = "does not define" in str(err) or "schema parsing failed" in str(err)
            raise DataError(
                f"{where}: its schema text does not define {schema.name}"
                if defined
                else f"{where}: its schema for {schema.name} cannot be parsed ({err})",
                hint="the message definition in the file is malformed",
            ) from err

    def _decode(self, decoder: Any, channel: Any, message: Any) -> Any:
        try:
            return decoder(message.data)
        except Exception as err:  # the payload comes from the file: any decoder error
            raise DataError(
                f"topic {channel.topic} in {self.path}: the message at log time "
                f"{message.log_time} ns does not decode as its schema ({type(err).__name__}: "
                f"{err})",
                hint="the message is damaged, or its schema does not match what was written",
            ) from err


def _json_message(data: bytes) -> Any:
    """A JSON message with attribute access, as the other decoders give (bytes fields stay
    base64 text, as foxglove's JSON schemas write them)."""
    import json
    from types import SimpleNamespace

    return json.loads(bytes(data), object_hook=lambda d: SimpleNamespace(**d))


def _schema_decoder(encoding: str, schema: Any, where: str) -> Any:
    if encoding == "protobuf":
        from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoders

        if schema.encoding != "protobuf":
            raise DataError(
                f"{where} is protobuf with a {schema.encoding or 'missing'} schema",
                hint="a protobuf channel needs its FileDescriptorSet as schema",
            )
        return ProtobufDecoders().decoder_for(encoding, schema)
    if schema.encoding == "ros2idl":
        return _idl_decoder(schema)
    if schema.encoding != "ros2msg":
        raise DataError(
            f"{where} has a {schema.encoding or 'missing'} schema for {schema.name}: tropha "
            "decodes CDR with ros2msg (.msg) or ros2idl definitions",
            hint="leave this topic out, or record the bag with ros2msg schemas "
            "(rosbag2's mcap storage writes .msg definitions by default)",
        )
    text = schema.data.decode(errors="replace")
    if any(line.strip() == "---" for line in text.splitlines()):
        raise DataError(
            f"{where} carries {schema.name}, whose schema is a service definition "
            "(request --- response, as rosbag2 records service events): mcap-ros2-support "
            "decodes message definitions only",
            hint="leave this topic out (choose the topics to read)",
        )
    from mcap_ros2.decoder import DecoderFactory

    return DecoderFactory().decoder_for("cdr", schema)


_IDL_SEPARATOR = "=" * 80 + "\n"


def _idl_decoder(schema: Any) -> Any:
    """CDR messages of a ros2idl schema, through rosbags' type store (the IDL and those of its
    dependencies, each after a separator line and an ``IDL: pkg/msg/Type`` line)."""
    from rosbags.typesys import Stores, get_types_from_idl, get_typestore

    text = schema.data.decode(errors="replace")
    parts = (
        [part.split("\n", 1)[1] for part in text.split(_IDL_SEPARATOR)[1:]]
        if text.startswith(f"{_IDL_SEPARATOR}IDL: ")
        else [text]
    )
    types: dict[str, Any] = {}
    for part in parts:
        # rosidl's IDL files start with #include lines, which rosbags' parser does not take;
        # the included types are in the schema already, each in its own part
        idl = "\n".join(line for line in part.splitlines() if not line.lstrip().startswith("#"))
        types.update(get_types_from_idl(idl))
    if schema.name not in types:
        raise ValueError(f"the schema text does not define {schema.name}")
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    return lambda data: store.deserialize_cdr(bytes(data), schema.name)


@dataclass(frozen=True)
class _Span:
    """A record the scan found: log times of its messages, its offset and body length."""

    start_ns: int
    end_ns: int
    offset: int
    length: int


def _record_name(opcode: int) -> str:
    """The MCAP record kind of ``opcode`` (``chunk``, ``attachment`` ...), for messages."""
    from mcap.opcode import Opcode

    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"unknown (opcode {opcode:#04x})"
