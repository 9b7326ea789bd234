"""``tropha dock --sim`` (and the coming ``--replay`` / ``--live``): options in, runs, results out.

Kept apart from ``cli/dock.py`` (train / offset) so that the procedure's heavier imports load
only when a procedure runs.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import click

from tropha_cli.cli.common import echo_json, progress_bar
from tropha_cli.errors import DataError, InputError, Interrupted

# The camera sees a whole receiver from about 0.4 m (closer, it overfills the image) to about
# 2.5 m (farther, the bank match has too few pixels): start distances outside are refused.
MIN_START_M, MAX_START_M = 0.4, 2.5


@dataclass(frozen=True)
class Overrides:
    """The procedure settings given on the command line (None: not given, keep the base's)."""

    threshold: float | None = None
    min_views: int | None = None
    retries: int | None = None
    tolerance_from: Path | None = None
    min_side_odds: float | None = None
    seek_moves: int | None = None
    centre_on_plateau: bool | None = None
    charge_until: str | None = None  # "600s", "0.5Ah" ...: charge, then undock
    undock: bool | None = None  # undock alone

    def or_profile(self, dock: Any) -> Overrides:
        """These, with a profile's ``[dock]`` settings (DockFiles) where none was given."""

        def pick(mine: Any, profile: Any) -> Any:
            return mine if mine is not None else profile

        return Overrides(
            threshold=pick(self.threshold, dock.threshold),
            min_views=pick(self.min_views, dock.min_views),
            retries=pick(self.retries, dock.retries),
            tolerance_from=self.tolerance_from,
            min_side_odds=pick(self.min_side_odds, dock.min_side_odds),
            seek_moves=self.seek_moves,
            centre_on_plateau=pick(self.centre_on_plateau, dock.centre_on_plateau),
            charge_until=self.charge_until,
            undock=self.undock,
        )

    def describe(self) -> list[str]:
        """The given overrides, for people ('threshold 2.5', ...)."""
        given = []
        if self.threshold is not None:
            given.append(f"threshold {self.threshold:g}")
        if self.min_views is not None:
            given.append(f"min views {self.min_views}")
        if self.min_side_odds is not None:
            given.append(f"side odds {self.min_side_odds:g}")
        if self.retries is not None:
            given.append(f"retries {self.retries}")
        if self.tolerance_from is not None:
            given.append(f"tolerance from {self.tolerance_from}")
        if self.seek_moves is not None:
            given.append(f"current-seeking moves {self.seek_moves}")
        if self.centre_on_plateau is not None:
            given.append(
                f"{'' if self.centre_on_plateau else 'no '}centring on the current's plateau"
            )
        if self.charge_until is not None:
            given.append(f"charge until {self.charge_until}, then undock")
        if self.undock:
            given.append("undock alone")
        return given


def procedure_config(overrides: Overrides, base: Any = None) -> Any:
    """The procedure's settings: ``base`` (default: today's defaults) with the overrides applied.

    Returns a ProcedureConfig (imported on use: --help must not load the procedure).
    """
    from tropha_cli.dock.calibration.rig_tolerance import tolerance_from_run
    from tropha_cli.dock.procedure.machine import ProcedureConfig

    config = ProcedureConfig() if base is None else base
    if overrides.threshold is not None:
        if not overrides.threshold >= 1.0:
            raise InputError(
                f"--threshold {overrides.threshold:g} is below 1",
                hint="a degree of belief is >= 1; the paper uses 1.8",
            )
        config = replace(config, threshold=overrides.threshold)
    if overrides.min_views is not None:
        config = replace(config, min_views=overrides.min_views)
    if overrides.min_side_odds is not None:
        config = replace(config, min_side_odds=overrides.min_side_odds)
    if overrides.retries is not None:
        config = replace(config, retries=overrides.retries)
    if overrides.tolerance_from is not None:
        config = tolerance_from_run(overrides.tolerance_from).apply(config)
    if overrides.seek_moves is not None:
        config = replace(config, seek=replace(config.seek, moves=overrides.seek_moves))
    if overrides.centre_on_plateau is not None:
        config = replace(config, plateau=replace(config.plateau, on=overrides.centre_on_plateau))
    if overrides.charge_until is not None:
        config = replace(config, charge_until=_charge_until(overrides.charge_until), undock=True)
    if overrides.undock:
        config = replace(config, undock_only=True)
    return config


def _charge_until(text: str) -> Any:
    """``--charge-until``: 600s, 10min, 2h, 0.5Ah, or 80% (the receiver battery's state of
    charge, as the charger reports it); InputError naming the option."""
    import re

    from tropha_cli.dock.procedure.machine import ChargeUntil

    found = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*(s|min|h|Ah|mAh|%)\s*", text)
    if found is None or float(found[1]) <= 0:
        raise InputError(
            f"--charge-until {text!r} is not a time, a charge or a battery share",
            hint="e.g. --charge-until 600s, 10min, 2h, 0.5Ah (amp-hours) or 80%",
        )
    value, unit = float(found[1]), found[2]
    if unit == "%":
        if value > 100:
            raise InputError(
                f"--charge-until {text}: a battery share is at most 100%", hint="e.g. 80%"
            )
        return ChargeUntil(battery_share=value / 100)
    if unit in ("Ah", "mAh"):
        return ChargeUntil(charge_ah=value / (1000 if unit == "mAh" else 1))
    return ChargeUntil(time_s=value * {"s": 1, "min": 60, "h": 3600}[unit])


def _start_distance(text: str) -> tuple[float, float]:
    parts = text.split(":")
    try:
        lo, hi = (float(parts[0]), float(parts[1])) if len(parts) == 2 else (float(text),) * 2
    except ValueError:
        raise InputError(
            f"--start-distance {text!r} is not MIN:MAX in metres",
            hint="e.g. --start-distance 0.5:1.5",
        ) from None
    if lo > hi:
        raise InputError(
            f"--start-distance {text!r}: MIN {lo:g} is more than MAX {hi:g}",
            hint=f"give the smaller distance first: --start-distance {hi:g}:{lo:g}",
        )
    if not (MIN_START_M <= lo <= hi <= MAX_START_M):
        raise InputError(
            f"--start-distance {text!r}: the camera sees a whole receiver from "
            f"{MIN_START_M:g} to {MAX_START_M:g} m",
            hint=f"give MIN:MAX within {MIN_START_M:g}:{MAX_START_M:g}, MIN <= MAX",
        )
    return lo, hi


def run_sim(
    folder: Path,
    *,
    robot: str | None,
    trials: int,
    seed: int,
    start_distance: str,
    faults: tuple[str, ...],
    jobs: int | None,
    overrides: Overrides,
    scheduler: str | None = None,
    plot_png: Path | None,
    as_json: bool,
    log: Path | None = None,
    log_dir: Path | None = None,
    start_view: float | None = None,
    errors: tuple[tuple[str, ...], tuple[str, ...]] = ((), ()),
    calibrate_mount: bool = False,
) -> None:
    """Run docking trials in a simulated world and print the trace or the summary."""
    from tropha_cli.dock.run import trials as sim_trials
    from tropha_cli.dock.run.inputs import DockInputs

    config = procedure_config(overrides)
    distance = _start_distance(start_distance)
    inputs = DockInputs.from_world(folder)  # checks the folder before any work
    names = _receivers(robot, tuple(r.name for r in inputs.bank.robots))
    if log is not None and trials > 1:
        raise InputError("--log writes one run", hint="with --trials N give --log-dir DIR instead")
    if start_view is not None and not 0.0 <= start_view < 360.0:
        raise InputError(
            f"--start-view {start_view:g} is not a viewpoint angle",
            hint="degrees 0..360, counter-clockwise from the receiver's right side (90 = its front)",
        )
    fixed, spread = _trial_errors(folder, errors)
    specs = sim_trials.draw_trials(
        trials, seed, names, distance, sim_trials.faults_named(faults), start_view, fixed, spread,
        calibrate_mount,
    )  # fmt: skip
    if log_dir is not None:
        log_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    if trials == 1:
        if log is None and log_dir is not None:
            log = log_dir / "trial-0000.mcap"
        results = [_one_trial(folder, specs[0], config, quiet=as_json, plot_png=plot_png, log=log)]
    else:
        results = _many_trials(folder, specs, config, (jobs, scheduler), log_dir, as_json)
        if plot_png is not None:
            from tropha_cli.dock.run.plots import write_trials_png

            write_trials_png(results, config, plot_png)
    summary = sim_trials.summarise(results, time.perf_counter() - started)
    if as_json:
        many = [r.to_json() for r in results] if trials > 1 else results[0].to_json()
        echo_json({**summary, "results": many})
    else:
        _print_summary(summary, results)
        if plot_png is not None:
            click.echo(f"picture      {plot_png}")
    _raise_for_failures(results, as_json)


def _receivers(robot: str | None, bank_names: tuple[str, ...]) -> tuple[str, ...]:
    """The receiver types trials draw from: ``--robot``'s, or the bank's."""
    from tropha_cli.sim.world import docking_world as world

    if robot is None:
        return bank_names
    known = [s.name for s in world.RECEIVERS]
    if robot not in known:
        raise InputError(
            f"--robot {robot!r} is not a receiver of the simulated world",
            hint=f"choose from {', '.join(known)} (X1 is in no bank: recognition must fail)",
        )
    return (robot,)


def _many_trials(folder, specs, config, where, log_dir, as_json) -> list:
    """Trials on ``where`` = (jobs, scheduler) with a progress bar; Ctrl-C reports those that
    finished."""
    from tropha_cli.dock.run import trials as sim_trials

    jobs, scheduler = where
    trials = len(specs)
    workers = jobs or os.cpu_count() or 1
    started = time.perf_counter()
    on = _where(workers, scheduler)
    try:
        with progress_bar(trials, f"docking {trials} trials on {on}", quiet=as_json) as bar:
            return sim_trials.run_trials(
                folder, specs, config, workers, on_result=lambda _r: bar.update(1),
                log_dir=log_dir, scheduler=scheduler,
            )  # fmt: skip
    except sim_trials.TrialsInterrupted as stop:
        _report_interrupted(stop.finished, trials, time.perf_counter() - started, as_json)
        raise  # _report_interrupted raises; this line is for the type checker


def _where(workers: int, scheduler: str | None) -> str:
    """Where many runs go, for the progress bar's label ("1 process", "the cluster ...")."""
    if scheduler:
        return f"the cluster {scheduler}"
    return f"{workers} process" + ("es" if workers > 1 else "")


def _raise_for_failures(results: list, as_json: bool) -> None:
    """Exit non-zero when a run did not dock: 130 for Ctrl-C, else the procedure's code."""
    from tropha_cli.dock.procedure.machine import INTERRUPTED
    from tropha_cli.errors import ProcedureError

    failed = [r for r in results if not r.docked]
    if not failed:
        return
    if results[0].code == INTERRUPTED:
        raise Interrupted(f"interrupted: {results[0].message}")
    if len(results) == 1:
        raise ProcedureError(f"docking failed: {results[0].code}: {results[0].message}")
    codes = ", ".join(sorted({r.code for r in failed}))
    raise ProcedureError(
        f"{len(failed)} of {len(results)} trials did not dock ({codes})",
        hint="each trial's result is in the summary" + (" (JSON)" if as_json else " above"),
    )


def _trial_errors(folder: Path, given: tuple[tuple[str, ...], tuple[str, ...]]) -> tuple:
    """The robot's errors in a world's trials: the world's own (sim prepare --error/--spread),
    then the command line's on top."""
    from tropha_cli.dock.run.world_file import world_errors

    world_fixed, world_spread = world_errors(folder)
    return _robot_errors(world_fixed + given[0], world_spread + given[1])


def _robot_errors(error_items: tuple[str, ...], spread_items: tuple[str, ...]) -> tuple:
    """--error and --spread as RobotErrors and ErrorSpread; InputError naming the item."""
    from tropha_cli.sim.world.errors import ErrorSpread, RobotErrors, parse_settings

    try:
        return (
            parse_settings(error_items, RobotErrors, "--error"),
            parse_settings(spread_items, ErrorSpread, "--spread"),
        )
    except ValueError as err:
        raise InputError(str(err), hint="see 'tropha dock --help' for the fields") from None


def _report_interrupted(finished: list, trials: int, wall_s: float, as_json: bool) -> None:
    """Ctrl-C ended a run of trials: the summary of those that finished, then exit 130."""
    from tropha_cli.dock.run import trials as sim_trials

    if finished:
        summary = sim_trials.summarise(finished, wall_s)
        if as_json:
            echo_json({**summary, "interrupted": True, "results": [r.to_json() for r in finished]})
        else:
            click.echo("", err=True)  # past the progress bar
            _print_summary(summary, finished)
    raise Interrupted(
        f"interrupted: {len(finished)} of {trials} trials finished"
        + (" (their summary is above)" if finished and not as_json else "")
    )


def _one_trial(folder, spec, config, *, quiet: bool, plot_png: Path | None, log: Path | None):
    from tropha_cli.dock.run import trials as sim_trials
    from tropha_cli.dock.run.inputs import DockInputs
    from tropha_cli.dock.run.trace import TraceRecorder

    inputs = DockInputs.from_world(folder)
    context = inputs.context(config)
    holder: dict = {}

    def truth() -> str:
        w = holder.get("world")
        return "" if w is None else w.truth_text()

    emit = (lambda _line: None) if quiet else click.echo
    recorder = TraceRecorder(emit, truth)
    if not quiet:
        click.echo(
            f"trial {spec.index} (seed {spec.seed}): receiver {spec.receiver}, start "
            f"{spec.start_distance_m:.2f} m away"
        )
    result = sim_trials.logged_trial(
        spec,
        inputs,
        context,
        log,
        recorder,
        on_world=lambda w: holder.__setitem__("world", w),
    )
    if log is not None and not quiet:
        click.echo(f"log          {log}")
    if plot_png is not None:
        from tropha_cli.dock.run.plots import write_run_png

        write_run_png(result, plot_png)
    return result


def _print_summary(summary: dict, results: list) -> None:
    n = summary["trials"]
    ok = round(summary["success_rate"] * n)
    click.echo(f"docked       {ok} of {n} ({summary['success_rate']:.1%})")
    acc = summary["recognition_accuracy"]
    click.echo(f"recognition  {'-' if acc is None else f'{acc:.1%}'} of accepted estimates right")
    fm = summary["final_misalignment"]
    if fm["lateral_mm_p95"] is not None:
        label = "p95" if n > 1 else "   "
        click.echo(
            f"coils        {label} lateral {fm['lateral_mm_p95']:.2f} mm, yaw {fm['yaw_deg_p95']:.2f} deg, "
            f"gap {fm['gap_mm_median']:.1f} mm (true, at the end)"
        )
        click.echo(f"current      {summary['charging_current_a_median']:.3f} A (median)")
    click.echo(
        f"moves        {summary['moves_median']:g} alignment moves, {summary['sim_time_s_median']:.0f} s "
        f"simulated (medians); {summary['wall_s']:.1f} s wall"
    )
    if summary["mount_calibrations_failed"]:
        click.echo(
            f"mount        {summary['mount_calibrations_failed']} of {n} trials' own calibration "
            "failed (they docked with the mount file's mount)"
        )
    if summary["failures"]:
        fails = ", ".join(f"{k} {v}" for k, v in sorted(summary["failures"].items()))
        click.echo(f"failures     {fails}")
        if n > 1:
            for r in results:
                if not r.docked:
                    click.echo(f"  trial {r.trial.index} ({r.receiver}): {r.code}: {r.message}")
    elif n == 1:
        click.echo(f"result       {results[0].code}: {results[0].message}")


def _parse_refs(items: tuple[str, ...]) -> dict[str, Path]:
    out = {}
    for item in items:
        robot, sep, path = item.partition("=")
        if not sep or not robot or not path:
            raise InputError(
                f"--ref {item!r} is not ROBOT=FILE", hint="e.g. --ref R1=refs/R1.dock.toml"
            )
        out[robot] = Path(path)
    return out


def replay_one(
    log_path: Path,
    *,
    bank: Path | None,
    refs: dict[str, Path],
    overrides: Overrides = Overrides(),
    emit=None,
    out: Path | None = None,
    exact: bool = False,
) -> dict:
    """Replay one log with the command line's overrides; its report (``replay_file``)."""
    from tropha_cli.dock.run.replay_file import replay_file

    return replay_file(
        log_path, bank=bank, refs=refs, configure=lambda c: procedure_config(overrides, base=c),
        changes=tuple(overrides.describe()), emit=emit, out=out, exact=exact,
    )  # fmt: skip


def run_replay(
    logs: tuple[Path, ...],
    *,
    check: bool,
    exact: bool = False,
    bank: Path | None,
    refs: tuple[str, ...],
    overrides: Overrides,
    as_json: bool,
    foreign: dict[str, Any] | None = None,
    plot_png: Path | None = None,
    out: Path | None = None,
    jobs: int | None = None,
    scheduler: str | None = None,
) -> None:
    """Replay logs through the procedure; print the trace (one log) or a summary (several).

    foreign: for bags that tropha did not write: camera_file, topics (image, camera_info, odom)
    (their perception runs, with ``bank``).
    """
    from tropha_cli.dock.run.dock_log import is_dock_log

    ref_paths = _parse_refs(refs)
    logs = _expand_logs(logs)
    if len(logs) == 1 and not is_dock_log(logs[0]):
        _replay_bag(logs[0], bank, ref_paths, foreign or {}, check=check, plot_png=plot_png,
                    out=out, as_json=as_json)  # fmt: skip
        return
    if out is not None and len(logs) > 1:
        raise InputError("--out writes one replayed log", hint="replay one log with --out")
    if out is not None and out.exists() and os.path.samefile(out, logs[0]):
        raise InputError(
            f"--out {out} is the log being replayed: writing it would destroy the log",
            hint="give --out a new file, e.g. replayed.mcap",
        )
    if plot_png is not None and len(logs) > 1:
        raise InputError("--plot draws one log", hint="replay one log with --plot")
    options: dict[str, Any] = dict(bank=bank, refs=ref_paths, overrides=overrides, exact=exact)
    started = time.perf_counter()
    if len(logs) == 1:
        reports = [replay_one(logs[0], emit=None if as_json else click.echo, out=out, **options)]
    else:
        reports = _replay_many(logs, options, jobs, scheduler, quiet=as_json)
    if plot_png is not None:
        from tropha_cli.dock.run.plots import write_log_png

        write_log_png(logs[0], plot_png)
    agreed = sum(1 for r in reports if r["agrees"])
    if as_json:
        wall_s = time.perf_counter() - started
        echo_json(
            {"logs": len(reports), "agree": agreed, "wall_s": wall_s,
             "summary": fleet_summary(reports), "results": reports}
        )  # fmt: skip
    else:
        for r in reports:
            _print_replay(r)
        if len(reports) > 1:
            _print_fleet_summary(reports)
    _raise_for_replays(reports, check, as_json)


def _expand_logs(given: tuple[Path, ...]) -> tuple[Path, ...]:
    """The logs to replay: each file; a rosbag2 bag folder (metadata.yaml) as one bag; any
    other folder's .mcap files and bag folders; a glob (quoted, so the shell left it) its
    matches. DataError naming what is not there."""
    import glob

    from tropha_cli.logs.bags import is_rosbag2_folder

    hint = "give .mcap files, a folder of them, a rosbag2 bag folder, a .db3 or a ROS 1 .bag"
    out: list[Path] = []
    for path in given:
        if not path.exists() and glob.has_magic(str(path)):
            matches = sorted(Path(p) for p in glob.glob(str(path)))
            if not matches:
                raise DataError(f"no log matches {path}", hint=hint)
            out += _expand_logs(tuple(matches))
        elif not path.exists():
            raise DataError(f"log {path} does not exist", hint=hint)
        elif path.is_dir() and not is_rosbag2_folder(path):
            inside = sorted(
                p for p in path.iterdir() if p.suffix == ".mcap" or is_rosbag2_folder(p)
            )
            if not inside:
                raise DataError(f"{path} holds no logs (.mcap files or bag folders)", hint=hint)
            out += inside
        else:
            out.append(path)
    return tuple(out)


def _replay_bag(path, bank, refs, foreign, *, check, plot_png, out, as_json) -> None:
    """A bag tropha did not write: its images through the procedure's perception."""
    from tropha_cli.dock.procedure.machine import ProcedureConfig
    from tropha_cli.dock.run.bag import BagTopics, perceive_bag

    if check:
        raise InputError(
            f"--check compares a docking log's decisions, and {path} is a bag tropha did "
            "not write: it holds none",
            hint="drop --check to run the procedure's perception on its images",
        )
    if out is not None:
        raise InputError(
            f"--out is for docking logs, and {path} is a bag tropha did not write: it holds no "
            "decisions to replay beside",
            hint="drop --out; --json gives the per-frame estimates, --plot draws them",
        )
    report = perceive_bag(
        path, bank_path=bank, camera_file=foreign.get("camera_file"), refs=refs,
        topics=BagTopics(**foreign.get("topics", {})),
        on_row=None if as_json else _echo_bag_row(ProcedureConfig().min_inliers),
    )  # fmt: skip
    if plot_png is not None:
        from tropha_cli.dock.run.plots import write_bag_png

        write_bag_png(report, plot_png)
    if as_json:
        echo_json(report)
    else:
        click.echo(
            f"{report['images']} images of {report['image_topic']}, a receiver recognised in "
            f"{report['recognised']}; {report['clock']}"
        )
        click.echo(_fused_text(report["fused"]))
        if plot_png is not None:
            click.echo(f"picture      {plot_png}")
    _check_recognised(report)


def _fused_text(fused: dict | None) -> str:
    """The fused estimate of a bag's frames, for people."""
    if fused is None:
        return "not fused: the bag has no odometry (nav_msgs/Odometry or TF odom -> base_link)"
    if fused["robot"] is None:
        return "fused: no frame showed a receiver"
    dob = "inf" if fused["degree_of_belief"] is None else f"{fused['degree_of_belief']:.2f}"
    what = (
        f"{fused['robot']} at {fused['view_est_deg']:.0f} deg, degree of belief {dob}, over "
        f"{fused['frames']} frames"
    )
    coil = (
        f"; its coil side is seen from {fused['coil_view_deg']:g} deg"
        if fused["coil_view_deg"] is not None
        else ""
    )
    if fused["accepted"]:
        return f"fused: accepted {what} at {fused['accepted_at_s']:.2f} s{coil}"
    return f"fused: not accepted, the last estimate {what}"


def _replay_many(
    logs: tuple[Path, ...], options: dict[str, Any], jobs: int | None, scheduler: str | None,
    *, quiet: bool,
) -> list[dict]:  # fmt: skip
    """Several logs on ``jobs`` processes or a Dask cluster (``fleet.run_all``), with a
    progress bar; each log's report, in the order given."""
    from tropha_cli.dock.run.fleet import FleetInterrupted, run_all

    with progress_bar(len(logs), f"replaying {len(logs)} logs", quiet=quiet) as bar:
        try:
            return run_all(
                _replay_quiet, logs, args=(options,), jobs=jobs, scheduler=scheduler,
                on_result=lambda _r: bar.update(1),
            )  # fmt: skip
        except FleetInterrupted as stop:
            raise Interrupted(
                f"interrupted: {len(stop.done)} of {len(logs)} logs replayed"
            ) from None


def fleet_summary(reports: list[dict]) -> dict[str, list[str]]:
    """Which logs agree, differ, ended early (incomplete) or could not be replayed (error)."""
    out: dict[str, list[str]] = {"agree": [], "differ": [], "incomplete": [], "error": []}
    for r in reports:
        kind = (
            "error" if "error" in r else "agree" if r["agrees"]
            else "differ" if r["divergence"] else "incomplete"
        )  # fmt: skip
        out[kind].append(r["log"])
    return out


def _print_fleet_summary(reports: list[dict]) -> None:
    summary = fleet_summary(reports)
    counts = ", ".join(f"{len(logs)} {kind}" for kind, logs in summary.items() if logs)
    click.echo(f"{len(summary['agree'])} of {len(reports)} logs agree ({counts})")
    for kind in ("differ", "incomplete", "error"):
        if summary[kind]:
            click.echo(f"  {kind}: " + ", ".join(summary[kind]))


def _print_replay(r: dict) -> None:
    """One log's replay report for people."""
    if "error" in r:
        click.echo(f"{r['log']}: ERROR: {r['error']}" + (f" ({r['hint']})" if r["hint"] else ""))
        return
    word = "agrees" if r["agrees"] else "DIFFERS" if r["divergence"] else "INCOMPLETE"
    click.echo(
        f"{r['log']}: {word}: {r['agreed']} of {r['decisions']} decisions as logged "
        f"({_tolerance_text(r['tolerance'])}); "
        f"{r['log_span_s']:.0f} s of log replayed in {r['replay_s']:.1f} s"
    )
    largest = {k: v for k, v in r["largest_difference"].items() if v > 0}
    if largest:
        click.echo(
            "  largest differences: "
            + ", ".join(f"{k} {v:.2g}" for k, v in sorted(largest.items()))
        )
    if r["versions_differ"]:
        click.echo(
            "  made with "
            + ", ".join(f"{d['name']} {d['log']}" for d in r["versions_differ"])
            + "; replayed with "
            + ", ".join(f"{d['name']} {d['replay']}" for d in r["versions_differ"])
        )
    if r["divergence"] is not None:
        click.echo(
            f"  first divergence at {r['divergence']['t_s']:.1f} s: {r['divergence']['text']}"
        )
    if r["first_rewording"] is not None:
        first = r["first_rewording"]
        click.echo(
            f"  {r['reworded']} agreeing decisions give their reason in other words; the "
            f"first at {first['t_s']:.1f} s: {first['text']}"
        )
    if r["incomplete"]:
        click.echo(f"  incomplete: {r['incomplete']}")
    if r.get("device_stop"):
        click.echo(f"  ended as a device failed (no replay can repeat it): {r['device_stop']}")
    if r["changed_inputs"]:
        click.echo(f"  changed: {', '.join(r['changed_inputs'])}")


def _raise_for_replays(reports: list[dict], check: bool, as_json: bool) -> None:
    """Exit non-zero for logs that could not be replayed, and (--check) for those that differ."""
    from tropha_cli.errors import ProcedureError

    where = " (JSON)" if as_json else " above"
    broken = [r for r in reports if "error" in r]
    if broken:
        raise DataError(
            f"{len(broken)} of {len(reports)} logs could not be replayed (the others' results "
            "are " + ("in the JSON)" if as_json else "above)"),
            hint="the error of each is given with it",
        )
    agreed = sum(1 for r in reports if r["agrees"])
    if check and agreed < len(reports):
        raise ProcedureError(
            f"{len(reports) - agreed} of {len(reports)} replayed logs differ from what was "
            "logged, or end before their result",
            hint="the first divergence of each is in the report" + where,
        )


def _tolerance_text(tolerance: dict) -> str:
    if tolerance["mode"] == "exact":
        return "bit for bit"
    return f"numbers within {tolerance['mm']:g} mm, {tolerance['deg']:g} deg"


def _replay_quiet(path: Path, options: dict) -> dict:
    """One log of several: its report, or (a damaged log, a missing bank) its error as a report,
    so that one bad log does not take the others' results with it."""
    from tropha_cli.errors import TrophaError

    try:
        return replay_one(path, **options)
    except TrophaError as err:
        return {"log": str(path), "agrees": False, "error": err.message, "hint": err.hint}


def _check_recognised(report: dict) -> None:
    """A foreign bag in which no frame shows a receiver is a failed perception (exit 5)."""
    from tropha_cli.errors import ProcedureError

    if report["images"] == 0:
        raise DataError(
            f"{report['log']}: {report['image_topic']} holds no images",
            hint="name the camera's topic with --image-topic",
        )
    if report["recognised"] == 0:
        best = max(report["estimates"], key=lambda r: r["inliers"])
        raise ProcedureError(
            f"no receiver was recognised in {report['images']} frames of {report['image_topic']} "
            f"(the best match, {best['robot']} at {best['t_s']:.2f} s, has {best['inliers']} "
            f"inliers; a receiver needs at least {report['min_inliers']})",
            hint="check that --bank holds these robots and --image-topic is their camera",
        )


def _echo_bag_row(min_inliers: int):
    """A printer of a foreign bag's frames, one line each."""

    def echo(row: dict) -> None:
        if not row["recognised"]:
            click.echo(
                f"{row['t_s']:7.2f} s  no receiver recognised: the best match, "
                f"{row['robot']} at {row['view_deg']:g} deg, has {row['inliers']} inliers "
                f"(at least {min_inliers} needed; {row['features']} features)"
            )
            return
        marker = (
            f", marker {'found' if row['marker_found'] else 'not found'}"
            if "marker_found" in row
            else ""
        )
        click.echo(
            f"{row['t_s']:7.2f} s  {row['robot']} at {row['view_deg']:g} deg, "
            f"{row['inliers']} inliers ({row['features']} features){marker}"
        )

    return echo


def run_live(
    profile_path: Path,
    *,
    settings: tuple[str, ...],
    log: Path | None,
    overrides: Overrides,
    plot_png: Path | None,
    as_json: bool,
) -> None:
    """Dock with the robot of a transmitter profile (real devices, or simulators in the loop)."""
    from tropha_cli.dock.run import live
    from tropha_cli.dock.run import trials as sim_trials
    from tropha_cli.dock.run.profile import load_transmitter_profile
    from tropha_cli.errors import ProcedureError

    profile = load_transmitter_profile(profile_path, settings)
    config = procedure_config(overrides.or_profile(profile.dock))
    if config.charge_until.battery_share > 0 and profile.charger.battery is None:
        raise InputError(
            f"--charge-until {overrides.charge_until}: {profile_path} maps no battery signal, "
            "so the charger's reports say nothing of the receiver battery",
            hint='add to [charger]: battery = { message = "...", signal = "..." } (the '
            "DBC's state-of-charge signal, in % or 0..1), or give a time or a charge in Ah",
        )
    started = time.perf_counter()
    if not as_json:
        parts = ", ".join(profile.simulated_parts) or "none"
        click.echo(f"{profile.name}: simulated parts: {parts}")
    emit = (lambda _line: None) if as_json else click.echo
    result = live.dock_live(profile, config, emit=emit, log=log)
    summary = sim_trials.summarise([result], time.perf_counter() - started)
    if as_json:
        echo_json({**summary, "results": result.to_json()})
    else:
        if log is not None:
            click.echo(f"log          {log}")
        _print_summary(summary, [result])
    if plot_png is not None and result.world is not None:
        from tropha_cli.dock.run.plots import write_run_png

        write_run_png(result, plot_png)
    from tropha_cli.dock.procedure.machine import INTERRUPTED

    if result.code == INTERRUPTED:
        raise Interrupted(f"interrupted: {result.message}; the base stopped, the charger off")
    if not result.docked:
        raise ProcedureError(f"docking failed: {result.code}: {result.message}")
