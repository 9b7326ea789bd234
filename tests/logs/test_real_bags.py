"""The reader on real ROS 2 bags (rosbag2's own test bags, written by libmcap and the Go writer)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tropha_cli.errors import DataError
from tropha_cli.logs.mcap_log import LogReader
from tropha_cli.logs.messages import stamp_ns

pytestmark = pytest.mark.realdata

TALKER = "rosbag2_py/test/resources/mcap/talker/talker.mcap"  # zstd chunks (Go writer)
ONLY_TOPICS = "rosbag2_cpp/test/rosbag2_cpp/bags/only_topics.mcap"  # uncompressed (libmcap)
CDR_TEST = "rosbag2_tests/resources/mcap/cdr_test/cdr_test_0.mcap"
WRONG_FORMAT = "rosbag2_tests/resources/mcap/wrong_rmw_test/wrong_rmw_test_0.mcap"
SERVICES = "rosbag2_tests/resources/mcap/bag_with_topics_and_service_events/"


def expected_counts(metadata_yaml: Path) -> dict[str, int]:
    """Topic -> message count from a rosbag2 metadata.yaml (its topics_with_message_count)."""
    section = metadata_yaml.read_text().split("topics_with_message_count:", 1)[1]
    # rosbag2 versions order an entry's two keys either way round: split at each entry's dash
    entries = re.split(r"\n\s*- (?=topic_metadata:|message_count:)", section)[1:]
    counts = {}
    for entry in entries:
        name, count = re.search(r"name: (\S+)", entry), re.search(r"message_count: (\d+)", entry)
        assert name and count, entry
        counts[name[1]] = int(count[1])
    assert counts, metadata_yaml
    return counts


def chunk_compressions(path: Path) -> set[str]:
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    return {c.compression for c in summary.chunk_indexes}


@pytest.mark.parametrize(
    "folder",
    ["rosbag2_py/test/resources/mcap/talker", "rosbag2_py/test/resources/mcap/convert_a",
     "rosbag2_py/test/resources/mcap/convert_b", "rosbag2_tests/resources/mcap/cdr_test",
     "rosbag2_transport/test/resources/mcap/test_bag_for_seek", SERVICES],
)  # fmt: skip
def test_topic_counts_agree_with_rosbag2_metadata(bags: Path, folder: str) -> None:
    (path,) = sorted((bags / folder).glob("*.mcap"))
    with LogReader(path) as reader:
        assert reader.damage is None and reader.indexed and reader.profile == "ros2"
        counts = {t.name: t.count for t in reader.topics()}
    wanted = expected_counts(bags / folder / "metadata.yaml")
    assert {k: counts.get(k) for k in wanted} == wanted


def test_zstd_chunks_decode(bags: Path) -> None:
    assert chunk_compressions(bags / TALKER) == {"zstd"}
    with LogReader(bags / TALKER) as reader:
        topic = [x.message.data for x in reader.messages(["/topic"])]
        logs = list(reader.messages(["/rosout"]))
    assert topic == [f"Hello, world! {i}" for i in range(10)]
    assert logs[0].message.msg == "Publishing: 'Hello, world! 0'"
    # header stamps and log times are different clocks: close here, never assumed equal
    assert abs(stamp_ns(logs[0].message) - logs[0].log_time_ns) < 10_000_000


def test_uncompressed_chunks_and_a_channel_without_messages(bags: Path) -> None:
    assert chunk_compressions(bags / ONLY_TOPICS) == {""}  # rosbag2's default: no compression
    with LogReader(bags / ONLY_TOPICS) as reader:
        counts = {t.name: t.count for t in reader.topics()}
        events = list(reader.messages(["/parameter_events"]))
        assert list(reader.messages(["/rosout"])) == []
    # /rosout has no entry in the file's statistics: counted, as zero
    assert counts == {"/rosout": 0, "/parameter_events": 7, "/events/write_split": 0}
    assert len(events) == 7 and events[0].message.node == "/introspection_client"
    times = [x.log_time_ns for x in events]
    assert times == sorted(times)


def test_basic_types_and_arrays_decode(bags: Path) -> None:
    with LogReader(bags / CDR_TEST) as reader:
        arrays = [x.message for x in reader.messages(["/array_topic"])]
        basic = [x.message for x in reader.messages(["/test_topic"])]
    assert len(arrays) == 4 and len(basic) == 3
    assert arrays[0].bool_values == [True, False, True]
    assert len(arrays[0].float64_values) == 3
    assert isinstance(basic[0].float64_value, float)


def test_a_message_encoding_that_is_not_cdr_is_a_clear_error(bags: Path) -> None:
    with LogReader(bags / WRONG_FORMAT) as reader:
        assert {t.message_encoding for t in reader.topics()} == {"wrong_format"}
        with pytest.raises(DataError, match="topic /(test|array)_topic .*'wrong_format'") as err:
            list(reader.messages())
        assert err.value.hint
        raw = list(reader.messages(["/test_topic"], decode=False))  # the bytes are still there
    assert len(raw) == 3 and all(isinstance(x.message, bytes) for x in raw)


def test_service_event_topics_are_a_clear_error_and_the_rest_reads(bags: Path) -> None:
    (path,) = (bags / SERVICES).glob("*.mcap")
    with LogReader(path) as reader:
        with pytest.raises(DataError, match="_service_event .*service definition"):
            list(reader.messages())
        strings = list(reader.messages(["/test_topic1", "/test_topic2"]))
    assert [x.message.string_value_default1 for x in strings] == ["Hello world!"] * 2


def test_a_split_bag_reads_file_after_file(bags: Path) -> None:
    folder = bags / "rosbag2_py/test/resources/mcap/wbag"
    totals: dict[str, int] = {}
    last = 0
    for path in sorted(folder.glob("wbag_*.mcap")):
        with LogReader(path) as reader:
            for item in reader.messages():
                assert item.log_time_ns >= last  # one time line across the split files
                last = item.log_time_ns
                totals[item.topic] = totals.get(item.topic, 0) + 1
    assert totals == expected_counts(folder / "metadata.yaml")


def test_a_real_bag_without_its_summary_is_stream_read(bags: Path, tmp_path: Path) -> None:
    from mcap.reader import make_reader

    original = bags / TALKER
    with open(original, "rb") as stream:
        footer_summary = make_reader(stream)
        summary = footer_summary.get_summary()
    assert summary is not None
    data_end = min(c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes)
    copy = tmp_path / "talker-nosummary.mcap"
    copy.write_bytes(original.read_bytes()[: data_end + 200])  # chunks and indexes, no summary
    with LogReader(copy) as reader:
        assert not reader.indexed and reader.damage is not None
        assert len(list(reader.messages(["/topic"]))) == 10  # every message is still there


def test_a_truncated_real_bag_reads_up_to_the_damage(bags: Path, tmp_path: Path) -> None:
    original = bags / ONLY_TOPICS
    data = original.read_bytes()
    copy = tmp_path / "cut.mcap"
    copy.write_bytes(data[: len(data) // 2])
    with LogReader(copy) as reader:
        got = list(reader.messages(decode=False))
        assert reader.damage is not None
        offset = int(re.match(r"truncated at byte (\d+) after (\d+) messages", reader.damage)[1])
        assert 8 <= offset <= len(data) // 2
    assert len(got) <= 7


def test_bag_folders_list_their_split_files_in_order(bags: Path, tmp_path: Path) -> None:
    from tropha_cli.logs import bag_files

    wbag = bags / "rosbag2_py/test/resources/mcap/wbag"
    assert [p.name for p in bag_files(wbag)] == [f"wbag_{i}.mcap" for i in range(5)]
    split = bags / "rosbag2_py/test/resources/mcap/reindex_test_bags/multiple_files"
    assert not (split / "metadata.yaml").exists()  # by the files' numbers then
    assert [p.name for p in bag_files(split)] == [f"multiple_files_{i}.mcap" for i in range(3)]
    single = bags / TALKER
    assert bag_files(single) == [single]
    (tmp_path / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  relative_file_paths:\n  - gone_0.mcap\n"
    )
    with pytest.raises(DataError, match="gone_0.mcap"):
        bag_files(tmp_path)
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="without MCAP files"):
        bag_files(tmp_path / "empty")
