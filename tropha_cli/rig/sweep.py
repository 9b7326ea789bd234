"""Run a sweep: per point move, wait for Idle, settle, sample N fresh readings, record.

Works on any stage with ``move_to``/``stop`` and any charger with ``enable``/``disable``/
``sample`` (the GRBL and CAN drivers, or test doubles). On Ctrl-C or any error it stops the
motion, disables charging, parks the stage after Ctrl-C when that is safe, keeps every row
written so far and raises a :class:`~tropha_cli.errors.TrophaError` that says what state the
stage is in (an unexpected error is re-raised as it is, after the same stop).

Per point the raw samples are written before the CSV row: the row declares the point done.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from tropha_cli.errors import Interrupted, TrophaError
from tropha_cli.geometry.coil_pose import Pose
from tropha_cli.rig.results import ResultsWriter, summarise

if TYPE_CHECKING:  # the drivers import pyserial and python-can; the sweep needs only their shape
    from tropha_cli.hw.charger import Charger
    from tropha_cli.hw.grbl import Stage

log = logging.getLogger(__name__)


@dataclass
class PointTiming:
    """Wall time of the parts of one point, in seconds."""

    move_s: float  # command, motion, wait for Idle
    settle_s: float
    sample_s: float  # waiting for N fresh frames
    record_s: float  # CSV row and raw samples
    total_s: float


@dataclass
class SweepOutcome:
    """What a finished sweep did."""

    measured: int
    skipped: int  # already in the results (resume)
    stage_state: str
    timings: list[PointTiming] = field(default_factory=list)


Progress = Callable[[int, int, dict[str, Any]], None]  # (done, total, row)


def run_sweep(
    stage: Stage,
    charger: Charger,
    plan: Sequence[tuple[int, Pose]],
    writer: ResultsWriter,
    sample_log: Any,
    samples: int,
    settle_s: float,
    park: Pose | None = None,
    progress: Progress | None = None,
    skipped: int = 0,
) -> SweepOutcome:
    """Measure every (index, pose) of ``plan``; rows go to ``writer`` as they are measured."""
    outcome = SweepOutcome(measured=0, skipped=skipped, stage_state="unknown")
    total = len(plan) + skipped
    try:
        charger.enable()
        for index, pose in plan:
            t0 = time.perf_counter()
            reached = stage.move_to(pose)  # on a stepper: the nearest whole step to the target
            t1 = time.perf_counter()
            if settle_s > 0:
                time.sleep(settle_s)
            t2 = time.perf_counter()
            start_ns = time.time_ns()
            readings = charger.sample(samples, time.time())
            end_ns = time.time_ns()
            t3 = time.perf_counter()
            row = _row(index, pose, reached, readings, start_ns, end_ns, writer.session)
            if sample_log is not None:
                # Raw samples first: the CSV row is what declares a point done (resume reads
                # only the CSV), so a kill in between costs a re-measurement, never raw data.
                wall_ns = [round(r.bus_time_s * 1e9) for r in readings]  # the frames' own stamps
                sample_log.write_point(index, pose, readings, wall_ns)
            writer.append(row)
            t4 = time.perf_counter()
            outcome.measured += 1
            outcome.timings.append(PointTiming(t1 - t0, t2 - t1, t3 - t2, t4 - t3, t4 - t0))
            if progress is not None:
                progress(skipped + outcome.measured, total, row)
    except BaseException as exc:
        # Whatever went wrong (Ctrl-C, a device, a full disk): stop motion, disable charging.
        state = _abort(stage, charger)
        done = f"{skipped + outcome.measured} of {total}"
        if isinstance(exc, KeyboardInterrupt):
            if state == "Idle" and park:
                state = _park(stage, park)
            raise Interrupted(
                f"interrupted after {outcome.measured} new points ({done} measured); "
                f"stage state: {state}; results kept in {writer.path}",
                hint="run the same command with --resume to measure the rest",
            ) from None
        if isinstance(exc, TrophaError):
            raise type(exc)(
                f"{exc.message}. Sweep stopped after {outcome.measured} new points ({done}); "
                f"stage state: {state}; results kept in {writer.path}",
                hint=exc.hint or "fix the cause, then run the same command with --resume",
            ) from exc
        log.error("sweep stopped (stage state: %s); results kept in %s", state, writer.path)
        raise
    _safe(charger.disable, "disable the charger")
    outcome.stage_state = _park(stage, park) if park else stage.state
    return outcome


def _row(
    index: int,
    pose: Pose,
    reached: Pose,
    readings: Sequence[Any],
    start_ns: int,
    end_ns: int,
    session: int,
) -> dict[str, Any]:
    currents = [r.current_a for r in readings]
    volts = [r.voltage_v for r in readings if r.voltage_v is not None]
    states = [r.status for r in readings if r.status is not None]
    counters = [r.counter for r in readings if r.counter is not None]
    lost = 0
    for a, b in zip(counters, counters[1:], strict=False):
        lost += max(b - a - 1, 0) if b >= a else 0
    return {
        "index": index,
        "lateral_mm": pose["lateral_mm"],
        "yaw_deg": pose["yaw_deg"],
        "gap_mm": pose["gap_mm"],
        # where the stage said it stopped; NaN for a dof it neither moves nor knows
        **{
            f"reached_{dof}": reached.get(dof, math.nan)
            for dof in ("lateral_mm", "yaw_deg", "gap_mm")
        },
        **summarise(currents),
        "voltage_v_mean": sum(volts) / len(volts) if volts else float("nan"),
        "status": max(set(states), key=states.count) if states else -1,
        "samples": len(readings),
        "lost_frames": lost,
        "t_start_ns": start_ns,
        "t_end_ns": end_ns,
        "session": session,
    }


def _abort(stage: Stage, charger: Charger) -> str:
    """Stop motion and charging after a failure; returns the stage state."""
    _safe(charger.disable, "disable the charger")
    try:
        return stage.stop()
    except Exception as err:  # reporting the original failure matters more
        log.warning("could not stop the stage: %s", err)
        return "unknown"


def _park(stage: Stage, park: Pose) -> str:
    try:
        stage.move_to(park)
    except TrophaError as err:
        log.warning("could not park the stage: %s", err)
    return stage.state


def _safe(action: Callable[[], Any], what: str) -> None:
    try:
        action()
    except Exception as err:
        log.warning("could not %s: %s", what, err)
