"""The results of a sweep: ``results.csv`` in the run folder, appended and flushed point by point.

The CSV opens with ``# key: value`` comment lines (rig profile and its hash, the controller's
banner, the DBC and its hash, tropha's version, the start time, the grid), then one header row
of column names with units, then one row per measured point. A resumed run appends a
``# resumed:`` line and carries on. Raw samples go to ``samples-<session>.mcap`` (see
``tropha_cli.logs.rig_samples``). Flushing after every row means a killed process loses nothing
it had measured (the operating system holds the data); a power cut may lose the last rows.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from tropha_cli.errors import DataError, InputError
from tropha_cli.rig.plan import point_key

RESULTS_NAME = "results.csv"
COLUMNS = (
    "index", "lateral_mm", "yaw_deg", "gap_mm",
    "current_a_mean", "current_a_std", "current_a_min", "current_a_max",
    "voltage_v_mean", "status", "samples", "lost_frames",
    "t_start_ns", "t_end_ns", "session",
)  # fmt: skip
HEADER_KEYS_MUST_MATCH = ("grid", "samples")  # a resume must measure the same thing


@dataclass
class Results:
    """A results file read back: header fields and rows (floats, ints for counters)."""

    header: dict[str, str]
    rows: list[dict[str, float]] = field(default_factory=list)

    def column(self, name: str) -> list[float]:
        """One column as a list."""
        return [row[name] for row in self.rows]


def grid_text(
    lateral_mm: Sequence[float], yaw_deg: Sequence[float], gap_mm: Sequence[float]
) -> str:
    """The grid as one header value, exact enough to compare on resume."""

    def join(values: Sequence[float]) -> str:
        return ",".join(f"{v:g}" for v in values)

    return f"lateral_mm={join(lateral_mm)};yaw_deg={join(yaw_deg)};gap_mm={join(gap_mm)}"


def summarise(currents: Sequence[float]) -> dict[str, float]:
    """Mean, standard deviation (population), min and max of the current samples."""
    n = len(currents)
    mean = sum(currents) / n
    var = sum((c - mean) ** 2 for c in currents) / n
    return {
        "current_a_mean": mean,
        "current_a_std": math.sqrt(var),
        "current_a_min": min(currents),
        "current_a_max": max(currents),
    }


def parse_results(text: str, source: Path) -> Results:
    """Parse the text of a results file (pure); a last row without its newline is left out.

    Such a row was cut short by a kill (rows are written whole, newline included); a resume
    measures that point again.
    """
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    header: dict[str, str] = {}
    data_lines: list[str] = []
    for line in text.splitlines():
        if line.startswith("#"):
            key, sep, value = line[1:].partition(":")
            if sep:
                header.setdefault(key.strip(), value.strip())
            continue
        if line.strip():
            data_lines.append(line)
    if not data_lines:
        raise DataError(
            f"{source} has no column header row", hint="is it a results.csv of 'tropha rig sweep'?"
        )
    reader = csv.DictReader(io.StringIO("\n".join(data_lines)))
    missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
    if missing:
        raise DataError(
            f"{source} lacks the column {missing[0]!r}",
            hint=f"expected columns: {', '.join(COLUMNS)}",
        )
    rows: list[dict[str, float]] = []
    for number, row in enumerate(reader, start=1):
        try:
            rows.append({k: float(v) for k, v in row.items() if k in COLUMNS})
        except (TypeError, ValueError):
            raise DataError(
                f"{source}: data row {number} is incomplete or not numeric: {row}"
            ) from None
    return Results(header, rows)


def read_results(run_dir: Path) -> Results:
    """Read ``RUN_DIR/results.csv``."""
    path = Path(run_dir) / RESULTS_NAME
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError(
            f"no {RESULTS_NAME} in {run_dir}", hint="pass the -o folder of 'tropha rig sweep'"
        ) from None
    return parse_results(text, path)


class ResultsWriter:
    """Appends one row per point to ``results.csv`` and flushes it at once."""

    def __init__(
        self, run_dir: Path, header: Mapping[str, str], resume: bool, now_iso: str
    ) -> None:
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / RESULTS_NAME
        self.done: set[tuple[float, float, float]] = set()
        self.session = 1
        self.previous_header: dict[str, str] = {}  # of the run being resumed
        try:
            self.run_dir.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise InputError(
                f"cannot make the run folder {self.run_dir}: {err.strerror or err}",
                hint="pick another -o folder",
            ) from err
        exists = self.path.exists() and self.path.stat().st_size > 0
        if exists and not resume:
            raise InputError(
                f"{self.path} exists already",
                hint="add --resume to continue that run, or pick another -o folder",
            )
        if exists:
            self._prepare_resume(header, now_iso)
            self._file: TextIO = open(self.path, "a", newline="")  # noqa: SIM115 - closed in close()
        else:
            self._file = open(self.path, "w", newline="")  # noqa: SIM115
            self._file.write("# tropha rig sweep results\n")
            for key, value in header.items():
                self._file.write(f"# {key}: {value}\n")
            self._file.write(",".join(COLUMNS) + "\n")
            self._file.flush()

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _prepare_resume(self, header: Mapping[str, str], now_iso: str) -> None:
        raw = self.path.read_bytes()
        if not raw.endswith(b"\n"):
            # the process died inside a row: drop the partial row, it is measured again
            cut = raw.rfind(b"\n") + 1
            with open(self.path, "r+b") as handle:
                handle.truncate(cut)
            raw = raw[:cut]
        old = parse_results(raw.decode(), self.path)
        self.previous_header = old.header
        for key in HEADER_KEYS_MUST_MATCH:
            if old.header.get(key) != header.get(key):
                raise InputError(
                    f"--resume: {self.path} was measured with {key} {old.header.get(key)!r}, "
                    f"this run asks for {header.get(key)!r}",
                    hint="resume with the same --lateral/--yaw/--gap/--samples, or start a new -o folder",
                )
        for row in old.rows:
            self.done.add(point_key(row))
        self.session = int(max((r["session"] for r in old.rows), default=0)) + 1
        with open(self.path, "a") as handle:
            handle.write(f"# resumed: {now_iso} session {self.session}\n")

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one point and flush it to the operating system."""
        values = []
        for name in COLUMNS:
            value = row["session"] if name == "session" else row[name]
            values.append(_fmt(value))
        self._file.write(",".join(values) + "\n")
        self._file.flush()
        self.done.add(point_key(row))  # type: ignore[arg-type]

    def close(self) -> None:
        """Close the file (everything is flushed already)."""
        if not self._file.closed:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.9g}"
    return str(value)


def iter_points(results: Results) -> Iterator[tuple[float, float, float, float]]:
    """(lateral_mm, yaw_deg, gap_mm, current_a_mean) per row."""
    for row in results.rows:
        yield row["lateral_mm"], row["yaw_deg"], row["gap_mm"], row["current_a_mean"]
