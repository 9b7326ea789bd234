"""``tropha rig``: drive the coil rig (GRBL stage + CAN charger), sweep, report, simulate.

Click only. Drivers, numpy and matplotlib are imported inside the commands, so that
``tropha rig sweep`` starts without OpenCV and ``tropha --help`` stays fast.
"""

from __future__ import annotations

import functools
import sys
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import click

from tropha_cli.cli.common import echo_json, parse_range
from tropha_cli.errors import Interrupted


def _profile_options(func: Callable[..., Any]) -> Callable[..., Any]:
    """The options every rig command shares: the profile and its overrides."""

    @click.option(
        "--rig", "rig_path", required=True, envvar="TROPHA_RIG", type=click.Path(path_type=Path),
        help="Rig profile (.toml), or sim: the built-in simulated rig (rigs/sim.toml in a clone). Env: TROPHA_RIG.",
    )  # fmt: skip
    @click.option("--stage-port", help="Override [stage] port (device, pty or pyserial URL).")
    @click.option(
        "--can-interface",
        help="Override [charger] interface (socketcan, slcan, pcan, virtual ...).",
    )
    @click.option("--can-channel", help="Override [charger] channel.")
    @click.option("--can-bitrate", type=int, help="Override [charger] bitrate (bit/s).")
    @click.option("--dbc", type=click.Path(path_type=Path), help="Override [charger] dbc.")
    @click.option("--set", "settings", multiple=True, metavar="FIELD=VALUE",
                  help="Override any profile field, e.g. --set stage.settle_ms=50 (repeatable).")  # fmt: skip
    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from tropha_cli.rig.profile import load_profile

        profile = load_profile(kwargs.pop("rig_path"), kwargs.pop("settings")).with_overrides(
            stage_port=kwargs.pop("stage_port"),
            can_interface=kwargs.pop("can_interface"),
            can_channel=kwargs.pop("can_channel"),
            can_bitrate=kwargs.pop("can_bitrate"),
            dbc=kwargs.pop("dbc"),
        )
        return func(*args, profile=profile, **kwargs)

    return wrapper


@click.group()
def rig() -> None:
    """Measure charging current against coil misalignment on the rig.

    \b
    A rig profile (rigs/*.toml) names the GRBL stage's serial port, how its axes map onto
    lateral offset (mm), yaw (deg) and gap (mm), and the charger's CAN bus and DBC.
    "sim://" as port or channel runs the built-in simulator:
      tropha rig sweep --rig sim --lateral -20:20:1 --yaw -30:30:5 -o run/
      tropha rig report run/
    """


@rig.command()
@_profile_options
@click.option(
    "--lateral",
    default="0",
    show_default=True,
    help="Lateral offsets, mm: start:stop:step or a list.",
)
@click.option(
    "--yaw", default="0", show_default=True, help="Yaw angles, degrees: start:stop:step or a list."
)
@click.option(
    "--gap", default=None, help="Gaps, mm (default: [stage.park] gap, else the current gap)."
)
@click.option(
    "--samples",
    default=5,
    show_default=True,
    type=click.IntRange(1, 10000),
    help="Fresh readings per point.",
)
@click.option(
    "--settle-ms",
    type=click.FloatRange(0),
    help="Wait after arriving (default: [stage] settle_ms).",
)
@click.option(
    "-o",
    "--output",
    "run_dir",
    required=True,
    type=click.Path(path_type=Path, file_okay=False),
    help="Run folder (made if missing): results.csv, samples-NNN.mcap, profile-NNN.toml.",
)
@click.option(
    "--resume", is_flag=True, help="Continue the run in the folder without repeating a point."
)
@click.option("--home", "home_first", is_flag=True, help="Run the homing cycle ($H) first.")
@click.option("--no-park", is_flag=True, help="Leave the stage at the last point.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def sweep(profile: Any, lateral: str, yaw: str, gap: str | None, samples: int, settle_ms: float | None,
          run_dir: Path, resume: bool, home_first: bool, no_park: bool, as_json: bool) -> None:  # fmt: skip
    """Measure the current over a grid of lateral offsets and yaw angles.

    The grid is visited in serpentine order and refused before any motion if a point is
    outside the profile's soft limits, or two values fall on one motor step (the stage
    stops on whole steps, $100..$102). Per point: move, wait until Idle, settle, take
    --samples fresh readings; each row is flushed to RUN/results.csv at once (raw samples
    in RUN/samples-NNN.mcap). Ctrl-C stops motion, disables charging and keeps the results;
    --resume measures only what is missing.

    \b
      tropha rig sweep --rig sim --lateral -20:20:1 --yaw -30:30:5 -o run/
      tropha rig sweep --rig sim --lateral -20:20:1 --yaw -30:30:5 -o run/ --resume
      tropha rig report run/
    """
    from tropha_cli.rig.plan import check_plan, check_resolution, serpentine
    from tropha_cli.rig.session import open_rig

    lateral_mm = parse_range(lateral, "--lateral")
    yaw_deg = parse_range(yaw, "--yaw")
    settle_s = (profile.stage.settle_ms if settle_ms is None else settle_ms) / 1000.0
    gap_mm = _gaps(profile, gap)
    # Refuse a bad grid before anything is opened (the gap, if it is the stage's current one,
    # is checked as soon as it is known, still before any motion but --home).
    if gap_mm is not None:
        check_plan(profile.stage, serpentine(lateral_mm, yaw_deg, gap_mm))
    else:
        check_plan(
            profile.stage, [{"lateral_mm": x, "yaw_deg": y} for y in yaw_deg for x in lateral_mm]
        )
    with open_rig(profile) as rig_:
        stage = rig_.stage
        # The motor steps are known once connected ($100..$102): refuse values one step merges.
        planned = {"lateral_mm": lateral_mm, "yaw_deg": yaw_deg, "gap_mm": gap_mm or []}
        axes = {dof: values for dof, values in planned.items() if dof in profile.stage.axes}
        check_resolution(axes, stage.stop_at, stage.min_grid_step)
        if home_first:
            stage.home()
        if gap_mm is None:
            gap_mm = [stage.pose().get("gap_mm", 0.0)]
        points = serpentine(lateral_mm, yaw_deg, gap_mm)
        check_plan(profile.stage, points)
        header = _run_header(profile, rig_, (lateral_mm, yaw_deg, gap_mm), samples, settle_s)
        outcome, elapsed = _measure(
            profile, rig_, points, header, run_dir, resume,
            samples=samples, settle_s=settle_s, park=not no_park,
        )  # fmt: skip
    summary = _sweep_summary(run_dir, points, outcome, elapsed, stage.garbled)
    if as_json:
        echo_json(summary)
    else:
        garbled = summary["stage_lines_garbled"]
        click.echo(
            f"measured {outcome.measured} points ({outcome.skipped} already there) in {elapsed:.1f} s; "
            f"results in {summary['results']}; stage {outcome.stage_state}"
            + (f"; {garbled} garbled GRBL lines skipped" if garbled else "")
        )


def _gaps(profile: Any, gap: str | None) -> list[float] | None:
    """The gaps to sweep: --gap's, the profile's park or fixed gap, or None (the stage's now)."""
    if gap is not None:
        return parse_range(gap, "--gap", example="2:10:2")
    for where in (profile.stage.park, profile.stage.fixed):
        if "gap_mm" in where:
            return [where["gap_mm"]]
    return None


def _run_header(profile: Any, rig_: Any, grid: tuple, samples: int, settle_s: float) -> dict:
    """What results.csv's header records of the run: the software, profile, rig and grid."""
    import hashlib

    from tropha_cli import __version__
    from tropha_cli.rig.results import grid_text

    stage = rig_.stage
    return {
        "tropha_version": __version__,
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "profile": str(profile.path),
        "profile_sha256": profile.sha256,
        "overrides": "; ".join(profile.overrides) or "none",  # --set, --stage-port ...
        "rig_name": profile.name,
        "controller": stage.banner or "unknown",
        "stage_steps_per_unit": stage.steps_per_unit_text(),  # arrivals are on whole steps
        "stage_port": rig_.stage_port,
        "charger": rig_.charger_where,
        "dbc": str(profile.charger.dbc),
        "dbc_sha256": hashlib.sha256(Path(profile.charger.dbc).read_bytes()).hexdigest(),
        "grid": grid_text(*grid),
        "samples": str(samples),
        "settle_ms": f"{settle_s * 1000:g}",
        "simulated": "yes" if rig_.sim is not None else "no",
    }


def _measure(profile, rig_, points, header, run_dir, resume, *, samples, settle_s, park):
    """Measure the points not yet in the run folder, with a progress bar; (outcome, seconds)."""
    from tropha_cli.logs.rig_samples import SampleLog, samples_path
    from tropha_cli.rig.plan import remaining
    from tropha_cli.rig.results import ResultsWriter
    from tropha_cli.rig.sweep import run_sweep

    now_iso = datetime.now(timezone.utc).isoformat(timespec="seconds")
    with ResultsWriter(run_dir, header, resume, now_iso) as writer:
        copy = run_dir / f"profile-{writer.session:03d}.toml"  # the profile as measured with
        copy.write_bytes(Path(profile.path).read_bytes())
        _warn_resumed(writer, header, profile)
        todo = remaining(points, writer.done)
        skipped = len(points) - len(todo)
        with SampleLog(samples_path(run_dir, writer.session)) as sample_log:
            bar = click.progressbar(length=len(points), label="sweep", show_eta=True, file=sys.stderr,
                                    item_show_func=_show_row)  # fmt: skip
            with bar:
                bar.update(skipped)

                def progress(done: int, total: int, row: dict[str, Any]) -> None:
                    bar.current_item = row  # type: ignore[attr-defined]
                    bar.update(1)

                started = time.perf_counter()
                outcome = run_sweep(
                    rig_.stage, rig_.charger, todo, writer, sample_log, samples, settle_s,
                    park=(profile.stage.park or None) if park else None, progress=progress,
                    skipped=skipped,
                )  # fmt: skip
                return outcome, time.perf_counter() - started


def _warn_resumed(writer: Any, header: dict, profile: Any) -> None:
    """Warn when a resumed run is measured differently from how it started."""
    before = writer.previous_header
    if before.get("profile_sha256", profile.sha256) != profile.sha256:
        click.echo("warning: the rig profile changed since this run started", err=True)
    if before.get("overrides", header["overrides"]) != header["overrides"]:
        click.echo(f"warning: this run started with the overrides {before['overrides']!r}, "
                   f"now {header['overrides']!r}", err=True)  # fmt: skip
    if writer.lacks_reached:
        click.echo(f"warning: {writer.path} predates the reached_* columns; the resumed points "
                   "record the commanded pose only", err=True)  # fmt: skip


def _sweep_summary(run_dir: Path, points: list, outcome: Any, elapsed: float, garbled: int) -> dict:
    """``rig sweep --json``."""
    import statistics

    return {
        "run_dir": str(run_dir),
        "results": str(run_dir / "results.csv"),
        "points": len(points),
        "measured": outcome.measured,
        "skipped": outcome.skipped,
        "elapsed_s": round(elapsed, 3),
        "stage_state": outcome.stage_state,
        # GRBL lines that did not read (a byte dropped or doubled on the line): skipped, asked again
        "stage_lines_garbled": garbled,
        "median_point_s": round(statistics.median(t.total_s for t in outcome.timings), 6)
        if outcome.timings
        else None,
    }


def _print_tolerance(tol: Any, paper: Any, fraction: float, offsets: dict | None) -> None:
    """``rig report``'s lines for people: the peak, the tolerances against the paper's."""
    assert isinstance(paper, dict)
    click.echo(f"peak current   {tol.peak_current_a:.3f} A at lateral {tol.highest_lateral_mm:g} mm, yaw {tol.highest_yaw_deg:g} deg "
               f"(gap {tol.gap_mm:g} mm, {tol.points} points)")  # fmt: skip
    if (tol.highest_lateral_mm, tol.highest_yaw_deg) != (tol.peak_lateral_mm, tol.peak_yaw_deg):
        click.echo(f"  on a plateau: measured from lateral {tol.peak_lateral_mm:g} mm, yaw {tol.peak_yaw_deg:g} deg "
                   f"({tol.peak_point_current_a:.3f} A), its point nearest the origin")  # fmt: skip
    click.echo(f"tolerance      current >= {fraction:.0%} of peak ({tol.threshold_a:.3f} A)")
    verdict = {True: "ok", False: "NOT met", None: "unknown: the grid ends first, sweep wider"}
    click.echo(
        f"  lateral      {tol.lateral_tolerance_mm:.1f} mm   (paper needs 10 mm: {verdict[paper['lateral_ok']]})"
    )
    click.echo(
        f"  yaw          {tol.yaw_tolerance_deg:.1f} deg  (paper needs 20 deg: {verdict[paper['yaw_ok']]})"
    )
    box = {True: "yes", False: "no", None: "unknown (the grid does not cover it)"}[paper["box_ok"]]
    click.echo(f"  paper box    +-10 mm x +-20 deg around the peak all above threshold: {box}")
    if tol.edge_limited:
        click.echo("  (a tolerance reaches the edge of the grid: it is a lower bound; sweep wider)")
    if offsets:
        units = {"lateral_mm": "mm", "yaw_deg": "deg", "gap_mm": "mm"}
        worst = ", ".join(f"{d.split('_')[0]} {v:g} {units[d]}" for d, v in offsets.items())
        click.echo(f"stage reached  the grid points to within {worst} (whole motor steps)")


def _show_row(row: Any) -> str | None:
    if not row:
        return None
    return f"{row['lateral_mm']:g} mm {row['yaw_deg']:g} deg: {row['current_a_mean']:.3f} A"


@rig.command()
@_profile_options
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def status(profile: Any, as_json: bool) -> None:
    """Show the stage's state and pose and the charger's latest values.

    \b
      tropha rig status --rig sim --json
      tropha rig status --rig my_rig.toml --stage-port /dev/ttyACM0 --can-channel can1
    """
    from tropha_cli.rig.session import open_rig

    with open_rig(profile) as rig_:
        report = rig_.stage.status()
        pose = rig_.stage.pose()
        reading = rig_.charger.read()
        out = {
            "stage": {
                "state": rig_.stage.state,
                "lateral_mm": pose.get("lateral_mm"),
                "yaw_deg": pose.get("yaw_deg"),
                "gap_mm": pose.get("gap_mm"),
                "port": rig_.stage_port,
                "controller": rig_.stage.banner,
                "raw": report.raw,
            },
            "charger": {
                "current_a": reading.current_a,
                "voltage_v": reading.voltage_v,
                "status": reading.status,
                # "CHG_State = 0 (off)": the value with its name in the DBC's value table
                "status_text": _status_text(rig_.charger.frames, reading.status),
                "enabled": rig_.charger.enabled,
                "bus": rig_.charger_where,
                "period_ms": rig_.charger.period_s * 1000,
                "age_ms": round((time.monotonic_ns() - reading.t_ns) / 1e6, 3),
            },
        }
    if as_json:
        echo_json(out)
        return
    s, c = out["stage"], out["charger"]
    click.echo(f"stage   {s['state']:<8} lateral {_num(s['lateral_mm'])} mm  yaw {_num(s['yaw_deg'])} deg  "
               f"gap {_num(s['gap_mm'])} mm   ({s['controller']} on {s['port']})")  # fmt: skip
    click.echo(f"charger current {c['current_a']:.3f} A  voltage {_num(c['voltage_v'])} V  status {c['status_text'] or c['status']}  "
               f"({c['bus']}, every {c['period_ms']:g} ms)")  # fmt: skip


@rig.command("charger")
@_profile_options
@click.option("--dry-run", is_flag=True,
              help="Print the frames without opening the bus (nothing is sent, nothing is read).")  # fmt: skip
@click.option("--json", "as_json", is_flag=True, help="Print the plan (and the charger's answer) as JSON.")  # fmt: skip
def charger_command(profile: Any, dry_run: bool, as_json: bool) -> None:
    """Show every frame tropha would send the charger, and check that it answers.

    \b
    The command frame when enabling and disabling (identifier, data in hex, every signal
    decoded), its heartbeat period, the enable / disable values, the limits (each must be set in
    [charger.command] and fit the DBC's range, or the profile is refused), and what ends the
    heartbeat. Without --dry-run the bus is opened and the charger's status is read once;
    charging is never enabled.
      tropha rig charger --rig my_rig.toml --dry-run
      tropha rig charger --rig sim --json
    """
    from tropha_cli.hw.charger_plan import frame_plan, plan_lines
    from tropha_cli.protocols.charger_frames import prepare_dbc

    plan = frame_plan(prepare_dbc(profile.charger), profile.charger)
    answer = None
    if not dry_run:
        from tropha_cli.rig.session import open_rig

        with open_rig(profile, stage=False) as rig_:
            reading = rig_.charger.read()
            answer = {
                "bus": rig_.charger_where,
                "current_a": reading.current_a,
                "status": reading.status,
                "status_text": _status_text(rig_.charger.frames, reading.status),
            }
    if as_json:
        echo_json({**plan, "dry_run": dry_run, "answer": answer})
        return
    for line in plan_lines(plan):
        click.echo(line)
    if answer is None:
        click.echo("dry run    the bus was not opened: nothing sent, nothing read")
    else:
        status = answer["status_text"] or answer["status"]
        click.echo(f"answer     {answer['bus']}: current {answer['current_a']:.3f} A, status {status} "
                   "(charging not enabled)")  # fmt: skip


def _status_text(frames: Any, status: float | None) -> str | None:
    """The charger's status with its DBC value name, or None without a status signal."""
    if status is None or frames.status is None or frames.status_signal is None:
        return None
    return str(frames.status_text(status))


def _num(value: float | None) -> str:
    return "-" if value is None else f"{value:g}"


@rig.command()
@_profile_options
@click.option(
    "--no-park", is_flag=True, help="Stay at the switches instead of going to [stage.park]."
)
def home(profile: Any, no_park: bool) -> None:
    """Run the homing cycle ($H) on a stage with limit switches, then park."""
    from tropha_cli.rig.session import open_rig

    with open_rig(profile, charger=False) as rig_:
        pose = rig_.stage.home()
        click.echo("homed; " + _pose_text(pose))
        if profile.stage.park and not no_park:
            pose = rig_.stage.move_to(profile.stage.park)
            click.echo("parked at " + _pose_text(pose))


def _pose_text(pose: dict[str, float]) -> str:
    units = {"lateral_mm": "mm", "yaw_deg": "deg", "gap_mm": "mm"}
    return "  ".join(f"{d.split('_')[0]} {pose[d]:g} {units[d]}" for d in units if d in pose)


@rig.command()
@_profile_options
@click.option("--lateral", type=float, help="Lateral offset, mm.")
@click.option("--yaw", type=float, help="Yaw, degrees.")
@click.option("--gap", type=float, help="Gap, mm.")
@click.option("--unlock", is_flag=True, help="Clear an alarm lock ($X) first, without homing.")
@click.option("--json", "as_json", is_flag=True, help="Print the reached pose as JSON.")
def move(
    profile: Any,
    lateral: float | None,
    yaw: float | None,
    gap: float | None,
    unlock: bool,
    as_json: bool,
) -> None:
    """Move the stage to a pose and wait until it is there (dofs not given stay put).

    \b
      tropha rig move --rig sim --lateral 5 --yaw 10
      tropha rig move --rig my_rig.toml --lateral 0 --unlock   # rig without homing switches
    """
    from tropha_cli.hw.stage_config import check_pose
    from tropha_cli.rig.session import open_rig

    target = {
        k: v
        for k, v in (("lateral_mm", lateral), ("yaw_deg", yaw), ("gap_mm", gap))
        if v is not None
    }
    if not target:
        raise click.UsageError("give at least one of --lateral, --yaw, --gap")
    check_pose(profile.stage, target)
    with open_rig(profile, charger=False) as rig_:
        if unlock:
            rig_.stage.unlock()
        pose = rig_.stage.move_to(target)
        state = rig_.stage.state
    if as_json:  # where the stage reports it is (on whole motor steps) and what was asked for
        echo_json({"stage": {"state": state, **pose}, "target": target})
    else:
        click.echo("at " + _pose_text(pose))


@rig.command()
@_profile_options
@click.option(
    "--duration", type=click.FloatRange(0), help="Stop after this many seconds (default: Ctrl-C)."
)
@click.option(
    "--rate",
    default=5.0,
    show_default=True,
    type=click.FloatRange(0.1, 100),
    help="Lines per second.",
)
@click.option("--enable", "enable", is_flag=True, help="Enable charging while monitoring.")
@click.option("--json", "as_json", is_flag=True, help="One JSON object per line.")
def monitor(profile: Any, duration: float | None, rate: float, enable: bool, as_json: bool) -> None:
    """Print the charger's live values (and frame counts) until Ctrl-C."""
    import json

    from tropha_cli.rig.session import open_rig

    with open_rig(profile, stage=False) as rig_:
        charger = rig_.charger
        if enable:
            charger.enable()
        start = time.monotonic()
        try:
            while duration is None or time.monotonic() - start < duration:
                reading = charger.read()
                stats = charger.stats()
                line = {"t_s": round(time.monotonic() - start, 3), "current_a": reading.current_a,
                        "voltage_v": reading.voltage_v, "status": reading.status, **stats}  # fmt: skip
                if as_json:
                    click.echo(json.dumps(line))
                else:
                    click.echo(f"{line['t_s']:8.2f} s  {reading.current_a:7.3f} A  {_num(reading.voltage_v):>6} V  "
                               f"status {reading.status}  frames {stats['frames']}  lost {stats['lost_frames']}")  # fmt: skip
                time.sleep(1.0 / rate)
        except KeyboardInterrupt:
            raise Interrupted("interrupted: monitor stopped; charging disabled") from None


@rig.command()
@click.argument("run_dir", type=click.Path(path_type=Path, file_okay=False))
@click.option("--fraction", default=0.9, show_default=True, type=click.FloatRange(0, 1, min_open=True),
              help="Tolerance: keep at least this share of the peak current.")  # fmt: skip
@click.option("--gap", type=float, help="Analyse this gap (default: the most measured one).")
@click.option(
    "-o",
    "--output",
    "out_png",
    type=click.Path(path_type=Path),
    help="PNG path (default RUN_DIR/report.png).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the analysis as JSON.")
def report(
    run_dir: Path, fraction: float, gap: float | None, out_png: Path | None, as_json: bool
) -> None:
    """Heatmap, curves and tolerance of a sweep, against the paper's 1 cm and 20 degrees.

    The tolerance along lateral offset and yaw is how far from the peak the current stays
    at or above --fraction of the peak current (the smaller side counts). The peak current is
    the highest measured (highest_at in the JSON); the peak the tolerances start from
    (peak_at) is where it was measured, or on a plateau (within 3 % of it) the plateau point
    nearest lateral 0, yaw 0, so that noise does not move it.

    \b
      tropha rig report run/ --json
      tropha rig report run/ --fraction 0.8 -o run/report-80.png
    """
    from tropha_cli.errors import DataError
    from tropha_cli.rig.plots import write_report_png
    from tropha_cli.rig.results import iter_points, reached_offsets, read_results
    from tropha_cli.rig.tolerance import analyse, to_grid

    results = read_results(run_dir)
    rows = list(iter_points(results))
    try:
        grid = to_grid(rows, gap)
        tol = analyse(grid, fraction)
    except ValueError as err:
        raise DataError(
            f"{run_dir / 'results.csv'}: {err}", hint="measure more points with 'tropha rig sweep'"
        ) from None
    title = f"{results.header.get('rig_name', '')} ({results.header.get('started', '')})".strip()
    png = write_report_png(grid, tol, out_png or run_dir / "report.png", title=title)
    offsets = reached_offsets(results)  # None: a file from before the reached_* columns
    out = {**tol.as_dict(), "reached_max_offset": offsets, "png": str(png),
           "results": str(run_dir / "results.csv")}  # fmt: skip
    if as_json:
        echo_json(out)
        return
    _print_tolerance(tol, out["paper"], fraction, offsets)
    click.echo(f"figure         {png}")


@rig.command()
@click.option("--rig", "rig_path", default=None, type=click.Path(path_type=Path),
              help="Profile whose [stage] axes and [sim] coils/charger to simulate (default: the built-in sim).")  # fmt: skip
@click.option(
    "--duration", type=click.FloatRange(0), help="Stop after this many seconds (default: Ctrl-C)."
)
@click.option("--boot-alarm/--boot-homed", default=True, show_default=True,
              help="Boot in Alarm like firmware with homing switches, or as if homed.")  # fmt: skip
def sim(rig_path: Path | None, duration: float | None, boot_alarm: bool) -> None:
    """Run the rig simulator standalone: GRBL on a pty, the charger behind an SLCAN pty."""
    from tropha_cli.rig.profile import load_profile
    from tropha_cli.sim.rig.rig import SimulatedRig

    # "sim": the built-in simulator profile, shipped in the package (works after pip install).
    profile = load_profile(rig_path or "sim")
    with SimulatedRig(
        profile, stage=True, charger=True, charger_transport="slcan", boot_alarm=boot_alarm
    ) as s:
        click.echo(f"GRBL 1.1 stage : {s.stage_port}")
        click.echo(f"SLCAN charger  : {s.can_channel}")
        click.echo(
            f"use: tropha rig status --rig {rig_path or 'sim'} --stage-port {s.stage_port} --can-interface slcan "
            f"--can-channel {s.can_channel} --set charger.options.sleep_after_open=0"
        )
        start = time.monotonic()
        try:  # from before the prompt: a Ctrl-C right after it is this stop, not a crash
            click.echo("Ctrl-C to stop.")
            sys.stdout.flush()
            while duration is None or time.monotonic() - start < duration:
                time.sleep(0.1)
        except KeyboardInterrupt:
            pass
    if duration is None:
        raise Interrupted("interrupted: simulator stopped")
