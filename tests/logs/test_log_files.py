"""The log writer and reader on files: layout, latching, damage, and what foreign writers do."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from log_runs import PERIOD_NS, write_run
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from tropha_cli.errors import DataError
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.logs import messages as m
from tropha_cli.logs.mcap_log import LogReader, LogWriter
from tropha_cli.logs.schemas import SCHEMAS

STRING_SCHEMA = "string data\n"


def summary_of(path: Path):  # noqa: ANN201 - mcap's Summary
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        return reader.get_header(), reader.get_summary()


def test_a_log_is_ros2_chunked_zstd_with_summary_and_indexes(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    count = write_run(path, 3.0)
    header, summary = summary_of(path)
    assert header.profile == "ros2"
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == count
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    assert all(c.message_index_offsets for c in summary.chunk_indexes)  # seekable by topic
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    with LogReader(path) as reader:
        assert reader.indexed and reader.damage is None


@pytest.mark.parametrize(("option", "name"), [("lz4", "lz4"), ("none", "")])
def test_other_chunk_compressions_read_back(tmp_path: Path, option: str, name: str) -> None:
    path = tmp_path / "run.mcap"
    count = write_run(path, 2.0, compression=option)
    _header, summary = summary_of(path)
    assert {c.compression for c in summary.chunk_indexes} == {name}
    with LogReader(path) as reader:
        assert len(list(reader.messages())) == count


def test_chunks_close_every_second_of_log_time(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path, 5.0)
    _header, summary = summary_of(path)
    spans = [c.message_end_time - c.message_start_time for c in summary.chunk_indexes]
    assert len(spans) >= 5
    assert max(spans) <= 1_000_000_000  # no chunk holds more than a second of the run


def test_tf_static_is_latched_as_rosbag2_records_it(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path, 0.5)
    _header, summary = summary_of(path)
    qos = {c.topic: c.metadata["offered_qos_profiles"] for c in summary.channels.values()}
    assert "durability: 1\n" in qos["/tf_static"]  # RMW_QOS_POLICY_DURABILITY_TRANSIENT_LOCAL
    assert "durability: 2\n" in qos["/odom"]  # volatile
    assert all(q.startswith("- history: ") and "reliability: 1" in q for q in qos.values())


def test_metadata_attachments_and_topics(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    bank = bytes(range(256)) * 10
    with LogWriter(path, metadata={"tropha_version": "0.1.0", "seed": "7"}) as log:
        log.attach("bank/demo.bank", bank, "application/zip", log_time_ns=5)
        log.attach("camera.yaml", b"image_width: 64\n", "application/yaml")
        log.add_metadata("settings", {"threshold": "1.8"})
        log.declare("/charger", m.BATTERY_STATE)  # never written: listed with 0 messages
        log.write("/odom", m.ODOMETRY, m.odometry(Pose2D(), 10), 10)
    with LogReader(path) as reader:
        assert reader.metadata() == {
            "tropha": {"tropha_version": "0.1.0", "seed": "7"},
            "settings": {"threshold": "1.8"},
        }
        attached = {a.name: a for a in reader.attachments()}
        assert attached["bank/demo.bank"].data == bank
        assert attached["bank/demo.bank"].media_type == "application/zip"
        assert attached["bank/demo.bank"].log_time_ns == 5
        assert reader.attachment("camera.yaml").data == b"image_width: 64\n"
        with pytest.raises(DataError, match="no attachment 'dock.ref'") as err:
            reader.attachment("dock.ref")
        assert "camera.yaml" in (err.value.hint or "")
        assert [(t.name, t.type, t.count) for t in reader.topics()] == [
            ("/charger", m.BATTERY_STATE, 0),
            ("/odom", m.ODOMETRY, 1),
        ]


def test_messages_come_in_log_time_order_with_publish_times(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with LogWriter(path) as log:
        for t in (30, 10, 20):
            log.write("/cmd_vel", m.TWIST, m.twist(t / 100), t, publish_time_ns=t + 1)
        log.write("/a", m.TWIST, m.twist(), 15)
    with LogReader(path) as reader:
        got = [(x.topic, x.log_time_ns, x.publish_time_ns) for x in reader.messages()]
        assert got == [
            ("/cmd_vel", 10, 11),
            ("/a", 15, 15),
            ("/cmd_vel", 20, 21),
            ("/cmd_vel", 30, 31),
        ]
        assert [x.log_time_ns for x in reader.messages(["/cmd_vel"])] == [10, 20, 30]
        assert reader.time_range_ns() == (10, 30)


def test_a_topic_that_is_not_there_names_those_that_are(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path, 0.2)
    with LogReader(path) as reader, pytest.raises(DataError, match="no topic /camera/rgb") as err:
        list(reader.messages(["/camera/rgb"]))
    assert "/odom" in (err.value.hint or "")


def test_writer_refuses_a_topic_with_two_types_and_unknown_schemas(tmp_path: Path) -> None:
    with LogWriter(tmp_path / "x.mcap") as log:
        log.write("/odom", m.ODOMETRY, m.odometry(Pose2D(), 0), 0)
        with pytest.raises(ValueError, match="carries nav_msgs/msg/Odometry"):
            log.write("/odom", m.TWIST, m.twist(), 1)
        with pytest.raises(ValueError, match="no schema for foo_msgs/msg/Bar"):
            log.write("/bar", "foo_msgs/msg/Bar", {}, 1)
        log.register_schema("foo_msgs/msg/Bar", "int32 value\n")
        log.write("/bar", "foo_msgs/msg/Bar", {"value": -3}, 2)
    with LogReader(tmp_path / "x.mcap") as reader:
        assert [x.message.value for x in reader.messages(["/bar"])] == [-3]


def test_a_file_that_cannot_be_written_is_a_data_error(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="cannot write the log"):
        LogWriter(tmp_path / "missing" / "run.mcap")


@pytest.mark.parametrize(
    ("content", "why"),
    [(b"", "is empty"), (b"%PDF-1.4 not a log\n" * 20, "does not start with the MCAP magic"),
     (json.dumps({"samples": []}).encode(), "does not start with the MCAP magic")],
)  # fmt: skip
def test_a_file_that_is_not_mcap_is_an_error_naming_it(
    tmp_path: Path, content: bytes, why: str
) -> None:
    path = tmp_path / "notes.mcap"
    path.write_bytes(content)
    with pytest.raises(DataError, match=why) as err:
        LogReader(path)
    assert str(path) in str(err.value) and err.value.hint


def test_a_missing_file_or_a_folder_is_a_data_error(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="cannot read the log"):
        LogReader(tmp_path / "nothing.mcap")
    with pytest.raises(DataError, match="is a folder, not an MCAP file"):
        LogReader(tmp_path)


def test_a_truncated_copy_reads_up_to_the_damage(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path, 6.0)
    with LogReader(path) as reader:
        full = [(x.topic, x.log_time_ns, repr(x.message)) for x in reader.messages()]
    _header, summary = summary_of(path)
    third_chunk = summary.chunk_indexes[3]
    for cut in (third_chunk.chunk_start_offset + 40, summary.chunk_indexes[-1].chunk_start_offset):
        damaged = tmp_path / f"cut-{cut}.mcap"
        damaged.write_bytes(path.read_bytes()[:cut])
        with LogReader(damaged) as reader:
            got = [(x.topic, x.log_time_ns, repr(x.message)) for x in reader.messages()]
            assert not reader.indexed
            where = f"truncated at byte {cut_start(cut, summary)} after {len(got)} messages"
            assert reader.damage is not None and reader.damage.startswith(where)
        assert 0 < len(got) < len(full)
        assert got == full[: len(got)]  # the prefix, intact and in order
        # everything of the chunks before the cut is there: at most ~1 s is lost
        assert full[len(got)][1] - got[-1][1] <= 1_000_000_000 + PERIOD_NS


def cut_start(cut: int, summary) -> int:  # noqa: ANN001 - mcap's Summary
    """Where the record that the cut falls into begins (the damage the reader reports)."""
    starts = [c.chunk_start_offset for c in summary.chunk_indexes if c.chunk_start_offset <= cut]
    return max(starts)


def test_a_file_with_a_corrupt_chunk_reads_up_to_it(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path, 4.0, compression="none")
    _header, summary = summary_of(path)
    chunk = summary.chunk_indexes[2]
    data = bytearray(path.read_bytes()[: summary.chunk_indexes[-1].chunk_start_offset])
    data[chunk.chunk_start_offset + chunk.chunk_length - 30] ^= 0xFF  # inside the records
    damaged = tmp_path / "corrupt.mcap"
    damaged.write_bytes(bytes(data))
    with LogReader(damaged) as reader:
        got = list(reader.messages())
        assert reader.damage is not None
        assert reader.damage.startswith(
            f"corrupt (CRCValidationError) at byte {chunk.chunk_start_offset}"
        )
    assert len(got) == messages_in_chunks(path, 2)  # those of the chunks before the bad one


def messages_in_chunks(path: Path, chunks: int) -> int:
    """How many messages the first ``chunks`` chunks of an intact file hold."""
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    with open(path, "rb") as stream:
        found = [r for r in StreamReader(stream, emit_chunks=True).records if isinstance(r, Chunk)]
    return sum(isinstance(r, Message) for c in found[:chunks] for r in breakup_chunk(c))


# -- what other writers write ------------------------------------------------------------


def foreign_log(path: Path, *, profile: str = "ros2", summary: bool = True, **kw: object) -> None:
    """A log as another writer makes it: std_msgs/String on /chatter, 5 messages."""
    options: dict = {"compression": CompressionType.NONE}
    if not summary:
        options.update(
            index_types=IndexType.NONE, repeat_channels=False, repeat_schemas=False,
            use_statistics=False, use_summary_offsets=False,
        )  # fmt: skip
    options.update(kw)
    with open(path, "wb") as stream:
        writer = Writer(stream, **options)
        writer.start(profile=profile, library="someone else")
        sid = writer.register_schema("std_msgs/msg/String", "ros2msg", STRING_SCHEMA.encode())
        cid = writer.register_channel("/chatter", "cdr", sid)
        idl = writer.register_schema("pkg/msg/Idl", "ros2idl", IDL_SCHEMA)
        idl_channel = writer.register_channel("/idl_topic", "cdr", idl)
        bad = writer.register_schema("pkg/msg/Bad", "ros2idl", b"module pkg { struct Bad {}; };")
        bad_channel = writer.register_channel("/bad_idl", "cdr", bad)
        writer.register_channel("/idl_silent", "cdr", bad)  # no messages: decodes as nothing
        from tropha_cli.logs.cdr import CdrEncoder

        cdr = CdrEncoder()
        cdr.register("std_msgs/msg/String", STRING_SCHEMA)
        for i in range(5):
            data = cdr.encode("std_msgs/msg/String", {"data": f"hi {i}"})
            writer.add_message(cid, log_time=100 + i, data=data, publish_time=0)
        cdr_int = b"\x00\x01\x00\x00" + (7).to_bytes(4, "little")
        writer.add_message(idl_channel, log_time=200, data=cdr_int, publish_time=0)
        writer.add_message(bad_channel, log_time=201, data=cdr_int, publish_time=0)
        writer.finish()


# A ros2idl schema as rosbag2 writes it: each IDL after a separator and an ``IDL:`` line
IDL_SCHEMA = (
    "=" * 80 + "\nIDL: pkg/msg/Idl\nmodule pkg { module msg { struct Idl { int32 x; }; }; };\n"
).encode()


def test_a_file_without_summary_is_stream_read(tmp_path: Path) -> None:
    path = tmp_path / "nosummary.mcap"
    foreign_log(path, summary=False)
    _header, summary = summary_of(path)
    assert summary is None  # really none
    with LogReader(path) as reader:
        assert not reader.indexed and reader.damage is None
        assert [x.message.data for x in reader.messages(["/chatter"])] == [
            f"hi {i}" for i in range(5)
        ]
        counts = {t.name: t.count for t in reader.topics()}
        assert counts == {"/chatter": 5, "/idl_topic": 1, "/bad_idl": 1, "/idl_silent": 0}


def test_an_empty_profile_with_cdr_channels_decodes(tmp_path: Path) -> None:
    path = tmp_path / "noprofile.mcap"
    foreign_log(path, profile="")
    with LogReader(path) as reader:
        assert reader.profile == ""
        assert [x.message.data for x in reader.messages(["/chatter"])][-1] == "hi 4"


def test_a_ros2idl_schema_decodes_and_a_broken_one_is_an_error_naming_the_topic(
    tmp_path: Path,
) -> None:
    """ros2idl schemas (as rosbag2 writes them for IDL-only types) decode through rosbags' type
    store; one whose text does not define its type is a DataError naming the topic."""
    path = tmp_path / "idl.mcap"
    foreign_log(path, compression=CompressionType.LZ4)
    with LogReader(path) as reader:
        assert [x.message.x for x in reader.messages(["/idl_topic"])] == [7]
        with pytest.raises(
            DataError, match="topic /bad_idl .* pkg/msg/Bad cannot be parsed"
        ) as err:
            list(reader.messages())
        assert err.value.hint and "malformed" in err.value.hint
        assert len(list(reader.messages(["/chatter"]))) == 5  # the rest still reads
        assert list(reader.messages(["/idl_silent"])) == []  # nothing to decode: no error
        raw = list(reader.messages(["/bad_idl"], decode=False))
        assert [x.message for x in raw] == [b"\x00\x01\x00\x00\x07\x00\x00\x00"]


@pytest.mark.parametrize(
    ("name", "text", "says"),
    [("pkg/msg/Point", "float64 x\nnot a field line at all !", "cannot be parsed")],
)
def test_a_schema_that_does_not_parse_is_an_error_naming_the_topic(
    tmp_path: Path, name: str, text: str, says: str
) -> None:
    """Decoded through mcap_ros2's public DecoderFactory: a schema text it can't parse is a
    DataError naming the topic, no traceback."""
    path = tmp_path / "schema.mcap"
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="x")
        sid = writer.register_schema(name, "ros2msg", text.encode())
        cid = writer.register_channel("/point", "cdr", sid)
        writer.add_message(cid, log_time=1, data=b"\x00\x01\x00\x00" + bytes(8), publish_time=1)
        writer.finish()
    with LogReader(path) as reader, pytest.raises(DataError, match=f"topic /point .*{says}"):
        list(reader.messages())


def test_a_damaged_message_is_an_error_naming_topic_and_time(tmp_path: Path) -> None:
    path = tmp_path / "bad.mcap"
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="x")
        sid = writer.register_schema(m.ODOMETRY, "ros2msg", SCHEMAS[m.ODOMETRY].encode())
        cid = writer.register_channel("/odom", "cdr", sid)
        writer.add_message(cid, log_time=42, data=b"\x00\x01\x00\x00\x01", publish_time=42)
        writer.finish()
    with LogReader(path) as reader, pytest.raises(DataError, match="/odom.* 42 ns"):
        list(reader.messages())


def test_image_payload_of_a_log_is_what_was_written(tmp_path: Path) -> None:
    path = tmp_path / "img.mcap"
    image = np.random.default_rng(5).integers(0, 255, (480, 640), dtype=np.uint8)
    with LogWriter(path) as log:
        log.write(
            "/camera/image_raw/compressed", m.COMPRESSED_IMAGE, m.compressed_image(image, 1, "c"), 1
        )
    with LogReader(path) as reader:
        (item,) = list(reader.messages())
        assert np.array_equal(m.decode_compressed_image(item.message), image)


def test_a_corrupt_chunk_in_an_indexed_file_is_a_data_error(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path, 3.0)
    _header, summary = summary_of(path)
    chunk = summary.chunk_indexes[1]
    data = bytearray(path.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0xFF  # zstd data, summary intact
    path.write_bytes(bytes(data))
    with LogReader(path) as reader:
        assert reader.indexed
        with pytest.raises(DataError, match=f"{path} is damaged") as err:
            list(reader.messages())
        assert err.value.hint


def test_a_write_that_fails_is_a_data_error_naming_the_log(tmp_path: Path) -> None:
    full = Path("/dev/full")  # Linux: every write fails with ENOSPC
    if not full.exists():
        pytest.skip("no /dev/full here")
    with pytest.raises(DataError, match=f"cannot write the log {full}") as err:
        LogWriter(full)
    assert "free space" in (err.value.hint or "")


def test_writing_to_a_closed_log_is_refused(tmp_path: Path) -> None:
    log = LogWriter(tmp_path / "x.mcap")
    log.close()
    log.close()  # twice is fine
    with pytest.raises(ValueError, match="is closed"):
        log.write("/cmd_vel", m.TWIST, m.twist(), 0)


def test_a_scanned_file_comes_in_log_time_order_across_overlapping_chunks(tmp_path: Path) -> None:
    path = tmp_path / "jumbled.mcap"
    times = [int(t) for t in np.random.default_rng(4).permutation(200) * 1000]
    with LogWriter(path, chunk_size=300) as log:  # many small chunks whose times overlap
        for t in times:
            log.write("/cmd_vel", m.TWIST, m.twist(t / 1e6), t)
    _header, summary = summary_of(path)
    assert len(summary.chunk_indexes) > 20
    end = max(c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes)
    scanned = tmp_path / "jumbled-nosummary.mcap"
    scanned.write_bytes(path.read_bytes()[:end])  # the chunks, without indexes or summary
    for name in (path, scanned):
        with LogReader(name) as reader:
            got = [(x.log_time_ns, x.message.linear.x) for x in reader.messages()]
            assert reader.indexed == (name == path)
            assert reader.time_range_ns() == (0, 199_000)
        assert got == [(t, t / 1e6) for t in sorted(times)]


def test_encoders_share_a_type_store_unless_a_definition_differs() -> None:
    """Every log's encoder shares one rosbags type store (its generated serialisers compiled
    once per process); an encoder given another definition of a type it has gets its own, and
    encodes by its own definition, the shared one unchanged."""
    from tropha_cli.logs.cdr import CdrEncoder

    note = "tropha_test/msg/Note"  # a type no other test defines
    first, second = CdrEncoder(), CdrEncoder()
    first.register(note, "string data\n")
    second.register(note, "string data\n")
    assert first._store is second._store
    text = b"\x00\x01\x00\x00" + (3).to_bytes(4, "little") + b"hi\x00"
    assert first.encode(note, {"data": "hi"}) == text
    other = CdrEncoder()
    other.register(note, "int32 data\n")  # the same name, another definition
    assert other._store is not first._store
    assert other.encode(note, {"data": 7}) == b"\x00\x01\x00\x00" + (7).to_bytes(4, "little")
    assert first.encode(note, {"data": "hi"}) == text
