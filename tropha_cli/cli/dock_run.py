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
# A logged image is not a live frame: the marker search may take as long as for an image file.
IMAGE_FILE_TIMEOUT_MS = 2000.0


@dataclass(frozen=True)
class Overrides:
    """The procedure settings given on the command line (None: not given, keep the base's)."""

    threshold: float | None = None
    min_views: int | None = None
    retries: int | None = None
    tolerance_from: Path | None = None
    min_side_odds: float | None = None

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
    return config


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
    plot_png: Path | None,
    as_json: bool,
    log: Path | None = None,
    log_dir: Path | None = None,
    start_view: float | None = None,
    errors: tuple[tuple[str, ...], tuple[str, ...]] = ((), ()),
) -> None:
    """Run docking trials in a simulated world and print the trace or the summary."""
    from tropha_cli.dock.run import trials as sim_trials
    from tropha_cli.dock.run.world_file import load_world
    from tropha_cli.sim.world import docking_world as world

    config = procedure_config(overrides)
    distance = _start_distance(start_distance)
    files = load_world(folder)  # checks the folder before any work
    bank_names = tuple(r.name for r in files.bank.robots)
    if robot is not None:
        known = [s.name for s in world.RECEIVERS]
        if robot not in known:
            raise InputError(
                f"--robot {robot!r} is not a receiver of the simulated world",
                hint=f"choose from {', '.join(known)} (X1 is in no bank: recognition must fail)",
            )
        names: tuple[str, ...] = (robot,)
    else:
        names = bank_names
    fault = world.Faults(
        marker_covered="marker-covered" in faults,
        dead_charger="dead-charger" in faults,
        push_after_align_m=0.020 if "push-20mm" in faults else 0.0,
        camera_dead="camera-dead" in faults,
    )
    if log is not None and trials > 1:
        raise InputError("--log writes one run", hint="with --trials N give --log-dir DIR instead")
    if log_dir is not None:
        log_dir.mkdir(parents=True, exist_ok=True)
    if start_view is not None and not 0.0 <= start_view < 360.0:
        raise InputError(
            f"--start-view {start_view:g} is not a viewpoint angle",
            hint="degrees 0..360, counter-clockwise from the receiver's right side (90 = its front)",
        )
    fixed, spread = _robot_errors(*errors)
    specs = sim_trials.draw_trials(trials, seed, names, distance, fault, start_view, fixed, spread)
    started = time.perf_counter()
    if trials == 1:
        if log is None and log_dir is not None:
            log = log_dir / "trial-0000.mcap"
        results = [_one_trial(folder, specs[0], config, quiet=as_json, plot_png=plot_png, log=log)]
    else:
        workers = jobs or os.cpu_count() or 1
        try:
            with progress_bar(
                trials,
                f"docking {trials} trials on {workers} process{'' if workers == 1 else 'es'}",
            ) as bar:
                results = sim_trials.run_trials(
                    folder, specs, config, workers, on_result=lambda _r: bar.update(1),
                    log_dir=log_dir,
                )  # fmt: skip
        except sim_trials.TrialsInterrupted as stop:
            _report_interrupted(stop.finished, trials, time.perf_counter() - started, as_json)
        if plot_png is not None:
            from tropha_cli.dock.run.plots import write_trials_png

            write_trials_png(results, config, plot_png)
    summary = sim_trials.summarise(results, time.perf_counter() - started)
    if as_json:
        echo_json(
            {
                **summary,
                "results": [r.to_json() for r in results] if trials > 1 else results[0].to_json(),
            }
        )
    else:
        _print_summary(summary, results)
        if plot_png is not None:
            click.echo(f"picture      {plot_png}")
    failed = [r for r in results if not r.docked]
    if failed:
        from tropha_cli.dock.procedure.machine import INTERRUPTED
        from tropha_cli.errors import ProcedureError

        if results[0].code == INTERRUPTED:
            raise Interrupted(f"interrupted: {results[0].message}")
        if trials == 1:
            raise ProcedureError(f"docking failed: {results[0].code}: {results[0].message}")
        codes = ", ".join(sorted({r.code for r in failed}))
        raise ProcedureError(
            f"{len(failed)} of {trials} trials did not dock ({codes})",
            hint="each trial's result is in the summary" + (" (JSON)" if as_json else " above"),
        )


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
    from tropha_cli.dock.run.trace import TraceRecorder

    context, matcher, inputs = sim_trials.load_trial_context(folder, config)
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
    result, sim = sim_trials.logged_trial(
        spec,
        context,
        matcher,
        inputs,
        log,
        recorder,
        on_world=lambda w: holder.__setitem__("world", w),
    )
    if log is not None and not quiet:
        click.echo(f"log          {log}")
    if plot_png is not None:
        from tropha_cli.dock.run.plots import write_run_png

        write_run_png(sim, result, plot_png, recorder.estimates)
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
    if summary["failures"]:
        fails = ", ".join(f"{k} {v}" for k, v in sorted(summary["failures"].items()))
        click.echo(f"failures     {fails}")
        if n > 1:
            for r in results:
                if not r.docked:
                    click.echo(f"  trial {r.spec.index} ({r.spec.receiver}): {r.code}: {r.message}")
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


_MATCHERS: dict[int, Any] = {}


def _matcher(bank: Any) -> Any:
    """One bank matcher (and FLANN index) per loaded bank, for replays of many logs in a process.

    The index is seeded, so a reused one scores exactly as a new one would.
    """
    from tropha_cli.bank.scoring import BankMatcher

    key = id(bank)
    if key not in _MATCHERS:
        if len(_MATCHERS) >= 4:
            _MATCHERS.pop(next(iter(_MATCHERS)))
        _MATCHERS[key] = (bank, BankMatcher(bank))
    return _MATCHERS[key][1]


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
    """Replay one log; its report as a dict (for people and for --json).

    out: write a copy of the log with the replayed decisions on /tropha/replay/event beside it.
    """

    from tropha_cli.dock.procedure.machine import ProcedureConfig
    from tropha_cli.dock.run.agreement import REPLAY_TOLERANCE, Tolerance
    from tropha_cli.dock.run.dock_log import load_inputs, read_dock_log
    from tropha_cli.dock.run.replay import replay
    from tropha_cli.dock.run.runner import Perception
    from tropha_cli.dock.run.setup import make_context
    from tropha_cli.dock.run.trace import TraceRecorder
    from tropha_cli.logs.provenance import differences, versions

    started = time.perf_counter()
    log = read_dock_log(log_path)
    inputs = load_inputs(log, bank, refs)
    try:
        logged = ProcedureConfig.from_json(log.settings["procedure"])
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(
            f"{log_path}: the procedure settings in its tropha.settings record are unreadable "
            f"({exc})",
            hint="the log was changed or damaged; replay another copy of it",
        ) from None
    config = procedure_config(overrides, base=logged)
    context = make_context(
        inputs.bank, inputs.bank_name, inputs.references, inputs.camera, inputs.mount,
        inputs.coil_x_m, inputs.gap_m, config,
    )  # fmt: skip
    perception = Perception.of(_matcher(inputs.bank), config)
    recorder: Any = TraceRecorder(emit) if emit is not None else None
    writer = None
    if out is not None:
        from tropha_cli.dock.run.dock_log import REPLAY_EVENT_TOPIC, DockLogRecorder, copy_log
        from tropha_cli.dock.run.runner import Recorders
        from tropha_cli.logs.mcap_log import LogWriter

        writer = LogWriter(out)
        copy_log(log_path, writer)
        replayed = DockLogRecorder(
            writer, inputs.camera, inputs.mount, event_topic=REPLAY_EVENT_TOPIC, streams=False
        )
        recorder = Recorders(recorder, replayed)
    try:
        tolerance = Tolerance.exact() if exact else REPLAY_TOLERANCE
        report = replay(log, context, perception, recorder, tolerance)
    finally:
        if writer is not None:
            writer.close()
    wall = time.perf_counter() - started
    span_s = (log.span_ns[1] - log.span_ns[0]) / 1e9
    start_ns = log.span_ns[0]
    div, reworded = report.divergence, report.first_rewording
    return {
        "log": str(log_path),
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
        "tolerance": tolerance.to_json(),
        "largest_difference": report.largest_difference,
        "versions": {"log": log.versions, "replay": versions()},
        "versions_differ": [
            {"name": n, "log": a, "replay": b} for n, a, b in differences(log.versions or {})
        ],
        "result": report.logged_result,
        # Nav2 DockRobot's result fields for the logged run (999 UNKNOWN when it has none)
        **_nav2_of(report),
        "changed_inputs": inputs.changed + overrides.describe(),
        "clock": "log time: the simulated clock for --sim runs, the host's for live runs",
        "log_span_s": span_s,
        "replay_s": wall,
        "speed_x": span_s / wall if wall > 0 else None,
        "decisions_per_s": report.decisions / wall if wall > 0 else None,
    }  # fmt: skip


def _nav2_of(report: Any) -> dict[str, Any]:
    from tropha_cli.dock.procedure.nav2 import dock_robot_result

    result = report.logged_result
    if result is None:
        return dock_robot_result("", "", report.retries, report.incomplete or "no result")
    return dock_robot_result(result["code"], result["phase"], report.retries, result["reason"])


def _difference_json(difference: Any, start_ns: int) -> dict[str, Any]:
    """Where a replayed command differs from the logged one (a Divergence), for the report."""
    return {
        "index": difference.index,
        "t_s": (difference.t_ns - start_ns) / 1e9,
        "text": difference.describe(),
    }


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
) -> None:
    """Replay logs through the procedure; print the trace (one log) or a summary (several).

    foreign: for bags that tropha did not write: camera_file, image_topic, camera_info_topic,
    odom_topic (their perception runs, with ``bank``).
    """
    from tropha_cli.dock.run.dock_log import is_dock_log
    from tropha_cli.errors import ProcedureError

    ref_paths = _parse_refs(refs)
    for path in logs:
        if not path.is_file():
            raise DataError(f"log {path} does not exist", hint="give the path of an .mcap file")
    if len(logs) == 1 and not is_dock_log(logs[0]):
        if check:
            raise InputError(
                f"--check compares a docking log's decisions, and {logs[0]} is a bag tropha did "
                "not write: it holds none",
                hint="drop --check to run the procedure's perception on its images",
            )
        for option, given in (("--plot", plot_png), ("--out", out)):
            if given is not None:
                raise InputError(
                    f"{option} is for docking logs, and {logs[0]} is a bag tropha did not write: "
                    "it holds no run to draw or to replay beside",
                    hint=f"drop {option}; --json gives the per-frame estimates",
                )
        report = perceive_bag(
            logs[0], bank_path=bank, refs=ref_paths, emit=None if as_json else click.echo,
            **(foreign or {}),
        )  # fmt: skip
        if as_json:
            echo_json(report)
        else:
            click.echo(
                f"{report['images']} images of {report['image_topic']}, a receiver recognised in "
                f"{report['recognised']}; {report['clock']}"
            )
        _check_recognised(report)
        return
    options: dict[str, Any] = dict(
        bank=bank,
        refs=ref_paths,
        overrides=overrides,
        exact=exact,
    )
    started = time.perf_counter()
    if out is not None and len(logs) > 1:
        raise InputError("--out writes one replayed log", hint="replay one log with --out")
    if out is not None and out.exists() and os.path.samefile(out, logs[0]):
        raise InputError(
            f"--out {out} is the log being replayed: writing it would destroy the log",
            hint="give --out a new file, e.g. replayed.mcap",
        )
    if len(logs) == 1:
        emit = None if as_json else click.echo
        reports = [replay_one(logs[0], emit=emit, out=out, **options)]
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        workers = min(len(logs), os.cpu_count() or 1)
        ctx = multiprocessing.get_context("spawn")
        reports = []
        with (
            progress_bar(len(logs), f"replaying {len(logs)} logs") as bar,
            ProcessPoolExecutor(workers, mp_context=ctx) as pool,
        ):
            futures = [pool.submit(_replay_quiet, p, options) for p in logs]
            for f in futures:
                reports.append(f.result())
                bar.update(1)
    agreed = sum(1 for r in reports if r["agrees"])
    if plot_png is not None:
        from tropha_cli.dock.run.plots import write_log_png

        if len(logs) > 1:
            raise InputError("--plot draws one log", hint="replay one log with --plot")
        write_log_png(logs[0], plot_png)
    if as_json:
        echo_json(
            {
                "logs": len(reports),
                "agree": agreed,
                "wall_s": time.perf_counter() - started,
                "results": reports,
            }
        )
    else:
        for r in reports:
            if "error" in r:
                click.echo(
                    f"{r['log']}: ERROR: {r['error']}" + (f" ({r['hint']})" if r["hint"] else "")
                )
                continue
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
            if r["changed_inputs"]:
                click.echo(f"  changed: {', '.join(r['changed_inputs'])}")
        if len(reports) > 1:
            click.echo(f"{agreed} of {len(reports)} logs agree")
    broken = [r for r in reports if "error" in r]
    if broken:
        raise DataError(
            f"{len(broken)} of {len(reports)} logs could not be replayed (the others' results "
            "are " + ("in the JSON)" if as_json else "above)"),
            hint="the error of each is given with it",
        )
    if check and agreed < len(reports):
        raise ProcedureError(
            f"{len(reports) - agreed} of {len(reports)} replayed logs differ from what was "
            "logged, or end before their result",
            hint="the first divergence of each is in the report"
            + (" (JSON)" if as_json else " above"),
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


def perceive_bag(
    path: Path,
    *,
    bank_path: Path | None,
    camera_file: Path | None,
    refs: dict[str, Path],
    image_topic: str | None,
    camera_info_topic: str | None,
    odom_topic: str | None,
    emit,
) -> dict:
    """Run the procedure's perception on a foreign bag's images; print and return the estimates."""
    from tropha_cli.bank.features import to_gray8
    from tropha_cli.bank.scoring import BankMatcher
    from tropha_cli.bank.store import load_bank
    from tropha_cli.dock.procedure.machine import ProcedureConfig
    from tropha_cli.dock.procedure.perception import (
        score_at_match_size,
        sight_marker,
        sighting_from_scores,
    )
    from tropha_cli.dock.procedure.receivers import Transmitter, receiver_types
    from tropha_cli.dock.run.files import load_reference
    from tropha_cli.errors import DataError
    from tropha_cli.geometry.docking import CameraMount
    from tropha_cli.logs import foreign
    from tropha_cli.logs.mcap_log import LogReader
    from tropha_cli.vision.camera_file import load_camera_file

    if bank_path is None:
        raise InputError(
            f"{path} is not a tropha docking log: replaying a foreign bag needs --bank",
            hint="give --bank BANK (and --camera-file if the bag has no CameraInfo) to run the "
            "procedure's perception on its images",
        )
    bank = load_bank(bank_path)
    references = {name: load_reference(p) for name, p in refs.items()}
    started = time.perf_counter()
    with LogReader(path) as reader:
        streams = foreign.choose_topics(reader, image_topic, camera_info_topic, odom_topic)
        camera = (
            load_camera_file(camera_file) if camera_file else foreign.camera_of(reader, streams)
        )
        if camera is None:
            raise DataError(
                f"{path} has no CameraInfo topic and no --camera-file was given",
                hint="give the camera file the images were taken with (--camera-file camera.yaml)",
            )
        matcher = BankMatcher(bank)
        # Receiver places need the bank's docking keys; without them, only the estimates print.
        try:
            kinds = receiver_types(bank, references, str(bank_path)) if references else None
        except DataError:
            kinds = None
        transmitter = Transmitter(camera, CameraMount(), 0.0, 0.0)
        rows = []
        first = None
        min_inliers = ProcedureConfig().min_inliers  # what the procedure needs to place a receiver
        for item in foreign.images(reader, streams):
            first = first or item
            scores, factor = score_at_match_size(item.image, matcher)  # as the procedure does
            inliers = scores.inliers
            flat = int(inliers.argmax())
            r, v = divmod(flat, inliers.shape[1])
            row = {
                "t_s": (item.log_time_ns - first.log_time_ns) / 1e9,
                "robot": bank.robots[r].name,
                "view_deg": bank.angles_deg[v],
                "inliers": int(inliers[r, v]),
                "features": scores.n_features,
                "recognised": int(inliers[r, v]) >= min_inliers,
            }
            if item.odometry is not None:
                row["odometry"] = [item.odometry.x_m, item.odometry.y_m, item.odometry.theta_rad]
            if kinds is not None:
                sighting = sighting_from_scores(scores, matcher, kinds, transmitter, factor)
                row["centre_xy_m"] = sighting.centre_xy_m
                marker = sight_marker(to_gray8(item.image), kinds[r], IMAGE_FILE_TIMEOUT_MS)
                row["marker_found"] = marker.found
            rows.append(row)
            if emit is not None and not row["recognised"]:
                emit(
                    f"{row['t_s']:7.2f} s  no receiver recognised: the best match, "
                    f"{row['robot']} at {row['view_deg']:g} deg, has {row['inliers']} inliers "
                    f"(at least {min_inliers} needed; {row['features']} features)"
                )
            elif emit is not None:
                emit(
                    f"{row['t_s']:7.2f} s  {row['robot']} at {row['view_deg']:g} deg, "
                    f"{row['inliers']} inliers ({row['features']} features)"
                    + (
                        f", marker {'found' if row.get('marker_found') else 'not found'}"
                        if "marker_found" in row
                        else ""
                    )
                )
    return {
        "log": str(path),
        "foreign": True,
        "image_topic": streams.image_topic,
        "camera_info_topic": streams.camera_info_topic,
        "odom_topic": streams.odom_topic,
        "images": len(rows),
        "recognised": sum(1 for r in rows if r["recognised"]),
        "min_inliers": min_inliers,
        "clock": foreign.clock_note(first) if first else "no images",
        "estimates": rows,
        "replay_s": time.perf_counter() - started,
        "agrees": None,  # nothing to compare: a foreign bag holds no decisions
    }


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
    started = time.perf_counter()
    if not as_json:
        parts = ", ".join(profile.simulated_parts) or "none"
        click.echo(f"{profile.name}: simulated parts: {parts}")
    emit = (lambda _line: None) if as_json else click.echo
    outcome = live.dock_live(profile, config, emit=emit, log=log)
    result = outcome.result
    summary = sim_trials.summarise([result], time.perf_counter() - started)
    if as_json:
        echo_json({**summary, "results": result.to_json()})
    else:
        if log is not None:
            click.echo(f"log          {log}")
        _print_summary(summary, [result])
    if plot_png is not None and outcome.world is not None:
        from tropha_cli.dock.run.plots import write_run_png

        write_run_png(outcome.world, result, plot_png, outcome.estimates)
    from tropha_cli.dock.procedure.machine import INTERRUPTED

    if result.code == INTERRUPTED:
        raise Interrupted(f"interrupted: {result.message}; the base stopped, the charger off")
    if not result.docked:
        raise ProcedureError(f"docking failed: {result.code}: {result.message}")
