"""The rig's raw samples file: a user of the general log writer and reader (issue 9, section 6)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pytest
from mcap.writer import CompressionType, Writer

from tropha_cli.errors import DataError
from tropha_cli.logs.mcap_log import LogReader
from tropha_cli.logs.rig_samples import TOPIC, SampleLog, read_samples, samples_path


@dataclass
class Reading:
    """The fields of hw.charger.ChargerReading that the samples file keeps."""

    t_ns: int
    current_a: float
    voltage_v: float | None
    status: int | None
    counter: int | None


POSE = {"lateral_mm": -2.5, "yaw_deg": 10.0, "gap_mm": 5.0}


def test_samples_round_trip_with_missing_fields(tmp_path: Path) -> None:
    path = samples_path(tmp_path, 1)
    assert path.name == "samples-001.mcap"
    with SampleLog(path) as log:
        log.write_point(
            0, POSE, [Reading(11, 0.5, 5.1, 3, 7), Reading(12, 0.25, None, None, None)], [100, 200]
        )
        log.write_point(1, {**POSE, "yaw_deg": 15.0}, [Reading(13, 0.0, 4.9, 0, 0)], [300])
    samples = list(read_samples(path))
    assert samples == [
        {"point_index": 0, "lateral_mm": -2.5, "yaw_deg": 10.0, "gap_mm": 5.0, "current_a": 0.5,
         "voltage_v": 5.1, "status": 3, "counter": 7, "t_monotonic_ns": 11},
        {"point_index": 0, "lateral_mm": -2.5, "yaw_deg": 10.0, "gap_mm": 5.0, "current_a": 0.25,
         "voltage_v": None, "status": None, "counter": None, "t_monotonic_ns": 12},
        {"point_index": 1, "lateral_mm": -2.5, "yaw_deg": 15.0, "gap_mm": 5.0, "current_a": 0.0,
         "voltage_v": 4.9, "status": 0, "counter": 0, "t_monotonic_ns": 13},
    ]  # fmt: skip
    with LogReader(path) as reader:  # a ROS 2 log like any other: CDR, with its schema
        (topic,) = reader.topics()
        assert (topic.name, topic.type, topic.count) == (TOPIC, "tropha_msgs/msg/ChargerSample", 3)
        assert [x.log_time_ns for x in reader.messages()] == [100, 200, 300]


def test_every_point_is_on_disk_before_the_next(tmp_path: Path) -> None:
    path = tmp_path / "samples-001.mcap"
    log = SampleLog(path)
    try:
        for index in range(3):
            log.write_point(index, POSE, [Reading(index, 0.1, 5.0, 1, index)], [index])
            # what a kill -9 would leave: the bytes on disk now, without the summary
            assert [s["point_index"] for s in read_samples(path)] == list(range(index + 1))
    finally:
        log.close()


def test_a_file_that_is_not_mcap_is_an_error_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "samples-001.mcap"
    path.write_text("point_index,current_a\n0,0.5\n")
    with pytest.raises(DataError, match="not an MCAP file") as err:
        list(read_samples(path))
    assert str(path) in str(err.value)


def test_an_mcap_file_of_something_else_is_an_error(tmp_path: Path) -> None:
    from tropha_cli.logs.mcap_log import LogWriter
    from tropha_cli.logs.messages import TWIST, twist

    path = tmp_path / "other.mcap"
    with LogWriter(path) as log:
        log.write("/cmd_vel", TWIST, twist(0.1), 1)
    with pytest.raises(DataError, match="holds no charger samples"):
        list(read_samples(path))


def test_a_session_killed_before_its_first_sample_has_none(tmp_path: Path) -> None:
    path = tmp_path / "samples-002.mcap"
    log = SampleLog(path)  # the kill comes before any point: only the header is on disk
    assert list(read_samples(path)) == []
    log.close()
    assert list(read_samples(path)) == []


def write_legacy(path: Path, records: list[dict], finish: bool = True) -> None:
    """A samples file as earlier tropha versions wrote it: JSON messages, unchunked."""
    stream = open(path, "wb")  # noqa: SIM115 - closed below
    writer = Writer(stream, use_chunking=False, compression=CompressionType.NONE)
    writer.start(profile="", library="tropha")
    sid = writer.register_schema("tropha.rig.ChargerSample", "jsonschema", b'{"type": "object"}')
    cid = writer.register_channel(TOPIC, "json", sid)
    for i, record in enumerate(records):
        writer.add_message(
            cid, log_time=i, data=json.dumps(record).encode(), publish_time=i, sequence=i
        )
    if finish:
        writer.finish()
    stream.close()


def test_files_of_earlier_versions_stay_readable(tmp_path: Path) -> None:
    records = [{"point_index": i, "current_a": 0.1 * i, "voltage_v": None} for i in range(4)]
    path = tmp_path / "samples-001.mcap"
    write_legacy(path, records)
    assert list(read_samples(path)) == records
    killed = tmp_path / "samples-002.mcap"
    write_legacy(killed, records, finish=False)
    killed.write_bytes(killed.read_bytes()[:-10])  # the last record torn by the kill
    assert list(read_samples(killed)) == records[:3]
