"""The results of a sweep: ``results.csv`` in the run folder, appended and flushed point by point.

The CSV opens with ``# key: value`` comment lines (rig profile and its hash, the controller's
banner, the DBC and its hash, tropha's version, the start time, the grid), then one header row
of column names with units, then one row per measured point. A resumed run appends a
``# resumed:`` line and carries on. ``lateral_mm``, ``yaw_deg`` and ``gap_mm`` are the grid point
as commanded (they identify the point); ``reached_*`` are where the stage reported it stopped,
which on a stepper is the nearest whole motor step. Files from before the ``reached_*`` columns
are read, and resumed in their own columns. Raw samples go to ``samples-<session>.mcap`` (see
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
REACHED_COLUMNS = ("reached_lateral_mm", "reached_yaw_deg", "reached_gap_mm")
COLUMNS = (
    "index", "lateral_mm", "yaw_deg", "gap_mm", *REACHED_COLUMNS,
    "current_a_mean", "current_a_std", "current_a_min", "current_a_max",
    "voltage_v_mean", "status", "samples", "lost_frames",
    "t_start_ns", "t_end_ns", "session",
)  # fmt: skip
REQUIRED_COLUMNS = tuple(c for c in COLUMNS if c not in REACHED_COLUMNS)  # older files lack those
HEADER_KEYS_MUST_MATCH = ("grid", "samples")  # a resume must measure the same thing


@dataclass
class Results:
    """A results file read back: header fields and rows (floats, ints for counters)."""

    header: dict[str, str]
    rows: list[dict[str, float]] = field(default_factory=list)
    columns: tuple[str, ...] = COLUMNS  # as in the file's column header row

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
    columns = tuple(reader.fieldnames or ())
    missing = [c for c in REQUIRED_COLUMNS if c not in columns]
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
    return Results(header, rows, columns)


def read_results(run_dir: Path) -> Results:
    """Read ``RUN_DIR/results.csv``."""
    path = Path(run_dir) / RESULTS_NAME
    try:
        text = path.read_text()
    except FileNotFoundError:
        # a missing file, not a bad option: the folder may be a run that never measured a point
        raise DataError(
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
        self.columns: tuple[str, ...] = COLUMNS  # a resumed file keeps its own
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
            self._file.write(",".join(self.columns) + "\n")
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
        unknown = [c for c in old.columns if c not in COLUMNS]
        if unknown:
            raise DataError(
                f"--resume: {self.path} has the column {unknown[0]!r}, which this tropha does not write",
                hint="resume it with the tropha version that started it, or start a new -o folder",
            )
        self.columns = old.columns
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
        values = [_fmt(row[name]) for name in self.columns]
        self._file.write(",".join(values) + "\n")
        self._file.flush()
        self.done.add(point_key(row))  # type: ignore[arg-type]

    @property
    def lacks_reached(self) -> bool:
        """Whether the file predates the ``reached_*`` columns (a resumed older run)."""
        return not set(REACHED_COLUMNS) <= set(self.columns)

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


def reached_offsets(results: Results) -> dict[str, float] | None:
    """Largest |reached - commanded| per dof over the rows; None for a file without ``reached_*``.

    On a stepper this is at most half a motor step (Grbl rounds to the nearest step); a dof the
    stage does not report (NaN) is left out.
    """
    if not set(REACHED_COLUMNS) <= set(results.columns):
        return None
    out: dict[str, float] = {}
    for column in REACHED_COLUMNS:
        dof = column.removeprefix("reached_")
        offsets = [abs(r[column] - r[dof]) for r in results.rows if not math.isnan(r[column])]
        if offsets:
            out[dof] = round(max(offsets), 6)
    return out


def iter_points(results: Results) -> Iterator[tuple[float, float, float, float]]:
    """(lateral_mm, yaw_deg, gap_mm, current_a_mean) per row."""
    for row in results.rows:
        yield row["lateral_mm"], row["yaw_deg"], row["gap_mm"], row["current_a_mean"]
