"""Raw charger samples of a sweep, one ``tropha_msgs/msg/ChargerSample`` per sample.

Written with the project's one log writer (ROS 2 MCAP, CDR) and flushed after every point, so
that a killed process leaves a file whose samples up to the last point can still be read.
Files of earlier versions (JSON messages, unchunked) stay readable.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from tropha_cli.errors import DataError
from tropha_cli.logs.mcap_log import LogReader, LogWriter
from tropha_cli.logs.messages import CHARGER_SAMPLE, header

TOPIC = "/rig/charger_samples"
FRAME_ID = "rig"
_MISSING = -1  # status and counter of a frame that carries none (CDR has no null)


def samples_path(run_dir: Path, session: int) -> Path:
    """``RUN_DIR/samples-001.mcap`` for session 1, and so on (one file per resumed session)."""
    return Path(run_dir) / f"samples-{session:03d}.mcap"


class SampleLog:
    """Writes raw samples to an MCAP file."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._log = LogWriter(self.path, compression="zstd")
        self._log.declare(TOPIC, CHARGER_SAMPLE)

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
            message = {
                "header": header(t_ns, FRAME_ID),
                "point_index": point_index,
                "lateral_mm": pose["lateral_mm"],
                "yaw_deg": pose["yaw_deg"],
                "gap_mm": pose["gap_mm"],
                "current_a": reading.current_a,
                "voltage_v": math.nan if reading.voltage_v is None else reading.voltage_v,
                "status": _MISSING if reading.status is None else reading.status,
                "counter": _MISSING if reading.counter is None else reading.counter,
                "t_monotonic_ns": reading.t_ns,
            }
            self._log.write(TOPIC, CHARGER_SAMPLE, message, t_ns)
        self._log.flush()  # the point's samples reach the OS before its CSV row is written

    def close(self) -> None:
        """Write the summary and close the file."""
        self._log.close()


def read_samples(path: Path) -> Iterator[dict[str, Any]]:
    """The samples of one file, also of one whose writer was killed (stops at the broken end).

    Raises DataError if the file is not MCAP or holds no charger samples.
    """
    with LogReader(path) as reader:
        topics = {t.name: t for t in reader.topics()}
        if not topics:
            return  # killed before its first sample, or a session that measured nothing
        if TOPIC not in topics:
            raise DataError(
                f"{path} holds no charger samples (no topic {TOPIC})",
                hint="give a samples-NNN.mcap file of a 'tropha rig sweep' run folder",
            )
        legacy = topics[TOPIC].message_encoding == "json"  # written before the CDR schema
        for item in reader.messages([TOPIC], decode=not legacy):
            yield json.loads(item.message) if legacy else _sample(item.message)


def _sample(msg: Any) -> dict[str, Any]:
    voltage = float(msg.voltage_v)
    return {
        "point_index": int(msg.point_index),
        "lateral_mm": float(msg.lateral_mm),
        "yaw_deg": float(msg.yaw_deg),
        "gap_mm": float(msg.gap_mm),
        "current_a": float(msg.current_a),
        "voltage_v": None if math.isnan(voltage) else voltage,
        "status": None if msg.status == _MISSING else int(msg.status),
        "counter": None if msg.counter == _MISSING else int(msg.counter),
        "t_monotonic_ns": int(msg.t_monotonic_ns),
    }
