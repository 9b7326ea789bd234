"""Replay one docking log file: read it, load its inputs (or those given instead), replay it
through the procedure, and give the report that ``tropha dock --replay`` prints and ``--json``
holds. Optionally write a copy of the log with the replayed decisions beside the logged ones.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tropha_cli.dock.procedure.machine import ProcedureConfig
from tropha_cli.dock.run.inputs import DockInputs
from tropha_cli.dock.run.replay import Divergence, ReplayReport
from tropha_cli.dock.run.runner import Recorder
from tropha_cli.errors import DataError


def replay_file(
    log_path: Path,
    *,
    bank: Path | None = None,
    refs: Mapping[str, Path] | None = None,
    configure: Callable[[ProcedureConfig], ProcedureConfig] = lambda config: config,
    changes: tuple[str, ...] = (),
    emit: Callable[[str], None] | None = None,
    out: Path | None = None,
    exact: bool = False,
) -> dict[str, Any]:
    """Replay one log; its report as a dict (for people and for --json).

    configure: the settings to replay with, from the logged ones (command-line overrides), which
    ``changes`` describes; emit: where the replayed run's trace goes; out: write a copy of the
    log with the replayed decisions on /tropha/replay/event beside it.
    """
    from tropha_cli.dock.run.agreement import REPLAY_TOLERANCE, Tolerance
    from tropha_cli.dock.run.dock_log import read_dock_log
    from tropha_cli.dock.run.replay import replay
    from tropha_cli.dock.run.trace import TraceRecorder

    started = time.perf_counter()
    log = read_dock_log(log_path)
    inputs = DockInputs.from_log(log, bank, refs)
    try:
        logged = ProcedureConfig.from_json(log.settings["procedure"])
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(
            f"{log_path}: the procedure settings in its tropha.settings record are unreadable "
            f"({exc})",
            hint="the log was changed or damaged; replay another copy of it",
        ) from None
    config = configure(logged)
    context, perception = inputs.context(config), inputs.perception(config)
    recorder: Any = TraceRecorder(emit) if emit is not None else None
    tolerance = Tolerance.exact() if exact else REPLAY_TOLERANCE
    if out is None:
        report = replay(log, context, perception, recorder, tolerance)
    else:
        with _replayed_copy(log_path, out, inputs) as replayed:
            from tropha_cli.dock.run.runner import Recorders

            report = replay(log, context, perception, Recorders(recorder, replayed), tolerance)
    wall = time.perf_counter() - started
    return report_json(log, report, tolerance, wall, [*inputs.changed, *changes])


@contextmanager
def _replayed_copy(log_path: Path, out: Path, inputs: DockInputs) -> Iterator[Recorder]:
    """A copy of the log at ``out``, and a recorder that adds the replayed decisions to it."""
    from tropha_cli.dock.run.dock_log import REPLAY_EVENT_TOPIC, DockLogRecorder, copy_log
    from tropha_cli.logs.mcap_log import LogWriter

    writer = LogWriter(out)
    try:
        copy_log(log_path, writer)
        yield DockLogRecorder(
            writer, inputs.transmitter.camera, inputs.transmitter.mount,
            event_topic=REPLAY_EVENT_TOPIC, streams=False,
        )  # fmt: skip
    finally:
        writer.close()


def report_json(
    log: Any, report: ReplayReport, tolerance: Any, wall_s: float, changed: list[str]
) -> dict[str, Any]:
    """A replay's report, as ``--json`` gives it."""
    from tropha_cli.logs.provenance import differences, versions

    span_s = (log.span_ns[1] - log.span_ns[0]) / 1e9
    start_ns = log.span_ns[0]
    div, reworded = report.divergence, report.first_rewording
    return {
        "log": str(log.path),
        "decisions": report.decisions,
        "agreed": report.agreed,
        "agrees": report.agrees and report.incomplete is None,
        "divergence": None
        if div is None
        else {**_difference_json(div, start_ns), "phase": div.phase, "logged": div.logged,
              "replayed": div.replayed},
        "reworded": report.reworded,
        "first_rewording": None if reworded is None else _difference_json(reworded, start_ns),
        "incomplete": report.incomplete or log.damage,
        # the run ended as a device failed (the runner's stop, which no replay can repeat)
        "device_stop": report.device_stop or None,
        "tolerance": tolerance.to_json(),
        "largest_difference": report.largest_difference,
        "versions": {"log": log.versions, "replay": versions()},
        "versions_differ": [
            {"name": n, "log": a, "replay": b} for n, a, b in differences(log.versions or {})
        ],
        "result": report.logged_result,
        # Nav2 DockRobot's result fields for the logged run (999 UNKNOWN when it has none)
        **_nav2_of(report),
        "changed_inputs": changed,
        "clock": "log time: the simulated clock for --sim runs, the host's for live runs",
        "log_span_s": span_s,
        "replay_s": wall_s,
        "speed_x": span_s / wall_s if wall_s > 0 else None,
        "decisions_per_s": report.decisions / wall_s if wall_s > 0 else None,
    }  # fmt: skip


def _nav2_of(report: ReplayReport) -> dict[str, Any]:
    from tropha_cli.dock.procedure.nav2 import dock_robot_result

    result = report.logged_result
    if result is None:
        return dock_robot_result("", "", report.retries, report.incomplete or "no result")
    return dock_robot_result(result["code"], result["phase"], report.retries, result["reason"])


def _difference_json(difference: Divergence, start_ns: int) -> dict[str, Any]:
    """Where a replayed command differs from the logged one (a Divergence), for the report."""
    return {
        "index": difference.index,
        "t_s": (difference.t_ns - start_ns) / 1e9,
        "text": difference.describe(),
    }
