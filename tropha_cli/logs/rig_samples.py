"""Raw charger samples of a sweep as MCAP (JSON encoding, one message per sample).

Unchunked and flushed after every point, so that a killed process leaves a file whose records
up to the last point can still be read (``read_samples`` stops quietly at a truncated end).
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

TOPIC = "/rig/charger_samples"
SCHEMA_NAME = "tropha.rig.ChargerSample"
SCHEMA = {
    "type": "object",
    "properties": {
        "point_index": {"type": "integer"},
        "lateral_mm": {"type": "number"},
        "yaw_deg": {"type": "number"},
        "gap_mm": {"type": "number"},
        "current_a": {"type": "number"},
        "voltage_v": {"type": ["number", "null"]},
        "status": {"type": ["integer", "null"]},
        "counter": {"type": ["integer", "null"]},
        "t_monotonic_ns": {"type": "integer"},
    },
}


def samples_path(run_dir: Path, session: int) -> Path:
    """``RUN_DIR/samples-001.mcap`` for session 1, and so on (one file per resumed session)."""
    return Path(run_dir) / f"samples-{session:03d}.mcap"


class SampleLog:
    """Writes raw samples to an MCAP file."""

    def __init__(self, path: Path) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self._stream = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._stream, use_chunking=False, compression=CompressionType.NONE)
        self._writer.start(profile="", library="tropha")
        schema_id = self._writer.register_schema(
            SCHEMA_NAME, "jsonschema", json.dumps(SCHEMA).encode()
        )
        self._channel = self._writer.register_channel(TOPIC, "json", schema_id)
        self._sequence = 0

    def __enter__(self) -> SampleLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write_point(
        self,
        point_index: int,
        pose: Mapping[str, float],
        samples: Sequence[Any],
        wall_ns: Sequence[int],
    ) -> None:
        """One message per sample (``ChargerReading``), log time = wall clock ns; then flush."""
        for reading, t_ns in zip(samples, wall_ns, strict=True):
            record = {
                "point_index": point_index,
                "lateral_mm": pose["lateral_mm"],
                "yaw_deg": pose["yaw_deg"],
                "gap_mm": pose["gap_mm"],
                "current_a": reading.current_a,
                "voltage_v": reading.voltage_v,
                "status": reading.status,
                "counter": reading.counter,
                "t_monotonic_ns": reading.t_ns,
            }
            self._writer.add_message(
                self._channel, log_time=t_ns, data=json.dumps(record).encode(), publish_time=t_ns,
                sequence=self._sequence,
            )  # fmt: skip
            self._sequence += 1
        self._stream.flush()

    def close(self) -> None:
        """Write the summary and close the file."""
        if not self._stream.closed:
            self._writer.finish()
            self._stream.close()


def read_samples(path: Path) -> Iterator[dict[str, Any]]:
    """The samples of one file, also of one whose writer was killed (stops at the broken end)."""
    from mcap.exceptions import McapError
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    with open(path, "rb") as stream:
        reader = StreamReader(stream, skip_magic=False)
        try:
            for record in reader.records:  # in file order, so a torn tail loses only itself
                if isinstance(record, Message):
                    yield json.loads(record.data)
        except (McapError, EOFError, ValueError, struct.error):  # a record cut short by a kill
            return
