"""``tropha dock``: the docking procedure (``--sim``, ``--replay``, ``--live``) and its parts:
train the docking reference, measure the docking offset and its move plan."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import click
from click_option_group import optgroup

from tropha_cli.cli.common import check_output_path, echo_json, marker_motion_options
from tropha_cli.cli.marker import (
    MARKER_HELP,
    camera_file_option,
    part_of_board_warning,
    timeout_option,
    warn_if_symmetric,
)

FILE = click.Path(dir_okay=False, path_type=Path)
FOLDER = click.Path(file_okay=False, path_type=Path)
FAULTS = ["marker-covered", "dead-charger", "push-20mm", "camera-dead"]


class DockGroup(click.Group):
    """``tropha dock``: ``--replay a.mcap b.mcap ...`` takes every log that follows it."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        out: list[str] = []
        i = 0
        while i < len(args):
            if args[i] != "--replay":
                out.append(args[i])
                i += 1
                continue
            i += 1
            logs = []
            while i < len(args) and not args[i].startswith("-"):
                logs.append(args[i])
                i += 1
            # click's own "--replay requires an argument" when none follows
            out += [item for log in logs for item in ("--replay", log)] or ["--replay"]
        return super().parse_args(ctx, out)


@click.group("dock", cls=DockGroup, invoke_without_command=True)
@optgroup.group("Where to dock (give one)")
@optgroup.option(
    "--sim", "sim_world", type=FOLDER,
    help="A simulated world folder (made by 'tropha sim prepare').",
)  # fmt: skip
@optgroup.option(
    "--replay", "replay_logs", type=click.Path(path_type=Path), multiple=True,
    help="Logged runs: replay each through the procedure and compare every decision (repeat "
    "it, give a folder of logs, or a quoted glob). A bag tropha did not write (MCAP, rosbag2 "
    "folder, .db3, ROS 1 .bag) gets the procedure's perception.",
)  # fmt: skip
@optgroup.option("--live", is_flag=True, help="The robot of --profile: its base, camera, charger.")
@optgroup.group("Simulated trials (--sim)")
@optgroup.option("--robot", help="The receiver type (default: a random one per trial).")
@optgroup.option("--trials", type=click.IntRange(min=1), default=1, show_default=True,
                 help="How many trials.")  # fmt: skip
@optgroup.option("--seed", type=int, default=0, show_default=True, help="Seed of the trials.")
@optgroup.option(
    "--start-distance", default="0.5:1.5", show_default=True,
    help="MIN:MAX metres from the receiver's centre to the transmitter's at the start.",
)  # fmt: skip
@optgroup.option(
    "--start-view", type=float,
    help="Start from this viewpoint of the receiver (degrees; 0 = its right side, 90 = front).",
)  # fmt: skip
@optgroup.option(
    "--fault", "faults", multiple=True, type=click.Choice(FAULTS),
    help="Something that goes wrong in the world (repeatable).",
)  # fmt: skip
@optgroup.option(
    "--error", "error_items", multiple=True, metavar="FIELD=VALUE",
    help="How the robot differs from its files, every trial (repeatable): mount_yaw_deg, "
    "mount_x_mm, mount_y_mm (the real mount minus mount.toml); wheel_left, wheel_right (true "
    "travel / counted, 1 = none); focal_scale, centre_shift_px=X,Y (real camera against the "
    "camera file); noise_sigma (grey levels, default 2), gain, offset (light); marker_hidden "
    "(share of the marker covered). None by default.",
)  # fmt: skip
@optgroup.option(
    "--spread", "spread_items", multiple=True, metavar="FIELD=VALUE",
    help="Errors drawn per trial, uniformly within +-VALUE around --error's (repeatable): "
    "mount_yaw_deg, mount_x_mm, mount_y_mm, wheel (each wheel's scale, 0.01 = 1 %), focal_scale.",
)  # fmt: skip
@optgroup.option(
    "--calibrate-mount", is_flag=True,
    help="Each trial's robot first calibrates its camera mount for itself (the motions of "
    "'dock calibrate-mount', 0.3 m in front of its receiver's marker) and docks with what it "
    "measured: the way back from a mount error (--error/--spread mount_*).",
)  # fmt: skip
@optgroup.option("--log-dir", type=FOLDER, help="Write each trial's MCAP log into this folder.")
@optgroup.group("Replayed logs (--replay)")
@optgroup.option(
    "--check", is_flag=True, help="Exit non-zero when a decision differs from the log."
)
@optgroup.option(
    "--exact", is_flag=True,
    help="Numbers must equal the logged ones bit for bit (default: within 1e-6 mm, 1e-6 deg "
    "and 1e-6 relative; discrete fields are always compared exactly).",
)  # fmt: skip
@optgroup.option(
    "--out", "out_file", type=FILE,
    help="Write a copy of the log with the replayed decisions on /tropha/replay/event.",
)  # fmt: skip
@optgroup.option("--bank", "bank_file", type=FILE, help="Score with this bank, not the logged one.")
@optgroup.option(
    "--ref", "ref_items", multiple=True,
    help="ROBOT=FILE, a dock reference instead of the logged one (repeatable).",
)  # fmt: skip
@optgroup.group("Bags tropha did not write (--replay BAG --bank BANK)")
@optgroup.option("--image-topic", help="Its image topic (default: the only one).")
@optgroup.option("--camera-info-topic", help="Its CameraInfo topic.")
@optgroup.option("--odom-topic", help="Its Odometry topic.")
@optgroup.option(
    "--camera-file", type=FILE, help="Without CameraInfo: the camera file of its images."
)
@optgroup.group("The live robot (--live)")
@optgroup.option(
    "--profile", "profile_file", type=FILE, envvar="TROPHA_TRANSMITTER",
    help="The transmitter profile (rigs/transmitter-sim.toml: every part simulated).",
)  # fmt: skip
@optgroup.option("--set", "settings", multiple=True,
                 help="FIELD=VALUE override of the profile (repeatable).")  # fmt: skip
@optgroup.group("Many runs (--sim --trials N, --replay LOGS...)")
@optgroup.option(
    "--jobs", type=click.IntRange(min=1),
    help="Processes on this machine (default: all cores; 1: in this process).",
)  # fmt: skip
@optgroup.option(
    "--scheduler", metavar="ADDRESS",
    help="Run them on a Dask cluster instead: tcp://HOST:PORT of its scheduler, or local:N for "
    "a cluster of N worker processes here (needs the extra tropha[dask]).",
)  # fmt: skip
@optgroup.group("The procedure's settings (every mode)")
@optgroup.option(
    "--tolerance-from", type=FOLDER,
    help="A 'tropha rig sweep' run of the coil pair: align to half its tolerance, charge at 90 % "
    "of its peak.",
)  # fmt: skip
@optgroup.option(
    "--threshold", type=float, help="Degree-of-belief threshold (default 1.8, the paper's)."
)
@optgroup.option(
    "--min-views", type=click.IntRange(min=1),
    help="Images fused before the receiver's type may be accepted (default 2; 1: the paper's rule).",
)  # fmt: skip
@optgroup.option(
    "--side-odds", "min_side_odds", type=click.FloatRange(min=0),
    help="How many times as likely the receiver's side must be as any other side before it is "
    "accepted (default 19; 0: off, as logs from before the test).",
)  # fmt: skip
@optgroup.option(
    "--retries", type=click.IntRange(min=0), help="Back-off-and-retry rounds (default 3)."
)
@optgroup.option(
    "--charge-until", metavar="TARGET",
    help="Once docked, charge until TARGET, then undock: a time (600s, 10min, 2h), a charge "
    "in amp-hours (0.5Ah, the current integrated) or the receiver battery's state of charge "
    "(80%, as the charger reports it: the profile's [charger] battery signal); the current is "
    "watched all along, and a drop is searched on the current, then re-aligned on the marker.",
)  # fmt: skip
@optgroup.option(
    "--undock", is_flag=True,
    help="Undock alone, a robot left docked: the charger off (checked: no current within 2 s), "
    "then back off to the staging distance; Nav2 UndockRobot's codes in --json.",
)  # fmt: skip
@optgroup.option(
    "--seek-moves", type=click.IntRange(min=0),
    help="Current-seeking: after the alignment, at most this many small moves towards the "
    "charging current's maximum when it is below the target (default 14; 0: off).",
)  # fmt: skip
@optgroup.option(
    "--centre-on-plateau/--no-centre-on-plateau", default=None,
    help="Then, charging at the charger's limit (where the current says nothing of the offset), "
    "find the current's edges sideways, each reading's position measured by the marker, and "
    "end halfway between them: the coils centred even with a camera mount that is off (at "
    "most 22 readings and 40 s; about 25 s more per docking). Default: off, or the profile's "
    "[dock] centre_on_plateau.",
)  # fmt: skip
@optgroup.group("Output")
@optgroup.option("--log", "log_file", type=FILE,
                 help="--sim, --live: write the run as a ROS 2 MCAP log.")  # fmt: skip
@optgroup.option("--plot", "plot_png", type=FILE, help="Write a top-down picture of the run (PNG).")
@optgroup.option("--json", "as_json", is_flag=True, help="Print the result as JSON for scripts.")
@click.pass_context
def dock(ctx: click.Context, **options: Any) -> None:
    """The docking procedure, and its parts: the marker's docking transform (Eq. 5).

    \b
    The whole procedure (find the receiver, go to its coil side, align, charge):
      tropha sim prepare out/world                 # a simulated world, once
      tropha dock --sim out/world                  # one docking with its trace
      tropha dock --sim out/world --trials 200 --json
      tropha dock --replay logs/demo.mcap --check  # every decision as logged?
      tropha dock --live --profile rigs/transmitter-sim.toml
    \b
    Its parts:
      tropha dock train IMAGE --camera-file camera.yaml --marker chessboard:7x6:20 \\
          --mount mount.toml -o dock_ref.toml     # at the docking position, once
      tropha dock offset IMAGE --ref dock_ref.toml  # where the docking pose is now
    """
    if ctx.invoked_subcommand is not None:
        return
    from tropha_cli.cli.dock_run import Overrides, run_live, run_replay, run_sim
    from tropha_cli.errors import InputError

    o = SimpleNamespace(**options)
    modes = [
        m for m, on in (("sim", o.sim_world), ("replay", o.replay_logs), ("live", o.live)) if on
    ]
    _check_mode_options(ctx, modes)
    overrides = Overrides(
        o.threshold, o.min_views, o.retries, o.tolerance_from, o.min_side_odds, o.seek_moves,
        o.centre_on_plateau, o.charge_until, o.undock or None,
    )  # fmt: skip
    output = {"plot_png": o.plot_png, "as_json": o.as_json}
    if o.sim_world is not None:
        run_sim(
            o.sim_world, robot=o.robot, trials=o.trials, seed=o.seed,
            start_distance=o.start_distance, faults=o.faults,
            errors=(o.error_items, o.spread_items), calibrate_mount=o.calibrate_mount,
            jobs=o.jobs, scheduler=o.scheduler, overrides=overrides,
            log=o.log_file, log_dir=o.log_dir, start_view=o.start_view, **output,
        )  # fmt: skip
    elif o.replay_logs:
        topics = {"image": o.image_topic, "camera_info": o.camera_info_topic, "odom": o.odom_topic}
        run_replay(
            o.replay_logs, check=o.check, exact=o.exact, bank=o.bank_file, refs=o.ref_items,
            overrides=overrides, foreign={"camera_file": o.camera_file, "topics": topics},
            out=o.out_file, jobs=o.jobs, scheduler=o.scheduler, **output,
        )  # fmt: skip
    elif o.live:
        if o.profile_file is None:
            raise InputError(
                "--live needs --profile (or TROPHA_TRANSMITTER)",
                hint="e.g. --profile rigs/transmitter-sim.toml, every part simulated",
            )
        run_live(o.profile_file, settings=o.settings, log=o.log_file, overrides=overrides, **output)
    else:
        names = ", ".join(sorted(dock.list_commands(ctx)))
        raise InputError(
            "say where to dock: --sim WORLD, --replay LOG.mcap or --live --profile P",
            hint=f"or run a part: tropha dock {{{names}}}; see 'tropha dock --help'",
        )


# The mode each mode-specific option of ``tropha dock`` is for; the others serve every mode.
_OPTION_MODES: dict[str, tuple[str, ...]] = {
    **dict.fromkeys(
        (
            "robot",
            "trials",
            "seed",
            "start_distance",
            "start_view",
            "faults",
            "error_items",
            "spread_items",
            "calibrate_mount",
            "log_dir",
        ),
        ("sim",),
    ),
    **dict.fromkeys(
        (
            "check",
            "exact",
            "out_file",
            "bank_file",
            "ref_items",
            "image_topic",
            "camera_info_topic",
            "odom_topic",
            "camera_file",
        ),
        ("replay",),
    ),  # fmt: skip
    **dict.fromkeys(("profile_file", "settings"), ("live",)),
    **dict.fromkeys(("jobs", "scheduler"), ("sim", "replay")),
    "log_file": ("sim", "live"),
}


def _check_mode_options(ctx: click.Context, modes: list[str]) -> None:
    """Refuse two modes at once, and an option given on the command line for another mode: it
    was silently ignored (``--replay LOG --robot R1`` replayed the log, R1 or not)."""
    from click.core import ParameterSource

    from tropha_cli.errors import InputError

    if len(modes) > 1:
        raise InputError(
            f"--{' and --'.join(modes)} are two ways to dock: give one",
            hint="run them one after the other",
        )
    if not modes:
        return
    flags = {p.name: p.opts[0] for p in ctx.command.params if p.opts}  # not group titles
    for name, wanted in _OPTION_MODES.items():
        if ctx.get_parameter_source(name) is ParameterSource.COMMANDLINE and modes[0] not in wanted:
            raise InputError(
                f"{flags[name]} is for {' and '.join('--' + w for w in wanted)}, not --{modes[0]}",
                hint=f"drop {flags[name]}, or see 'tropha dock --help' for what --{modes[0]} takes",
            )


@dock.command("train")
@click.argument("image", type=click.Path(dir_okay=False, path_type=Path))
@camera_file_option()
@click.option("--marker", "marker_text", required=True, help=MARKER_HELP)
@click.option(
    "--mount",
    "mount_file",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Camera mount on the transmitter (TOML, [mount] x_mm y_mm z_mm roll_deg pitch_deg yaw_deg).",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="The dock reference to write (TOML).",
)
@timeout_option()
@click.option("--json", "as_json", is_flag=True, help="Print JSON for scripts.")
def train(
    image: Path,
    camera_file: Path,
    marker_text: str,
    mount_file: Path,
    output: Path,
    timeout_ms: float,
    as_json: bool,
) -> None:
    """Store the marker pose seen from the docking position (IMAGE) as the dock reference."""
    from tropha_cli.dock.procedure.alignment import train_reference
    from tropha_cli.dock.run.files import read_gray_image, save_reference
    from tropha_cli.geometry.mount_file import load_mount_file
    from tropha_cli.vision.camera_file import load_camera_file
    from tropha_cli.vision.marker import parse_marker_spec

    spec = parse_marker_spec(marker_text)  # a bad spec fails before any file is read
    warn_if_symmetric(spec)
    check_output_path(output, what="dock reference")
    camera = load_camera_file(camera_file)
    mount = load_mount_file(mount_file)
    gray = read_gray_image(image)
    ref, pose = train_reference(gray, marker_text, camera, mount, str(image), timeout_ms=timeout_ms)
    part_warning = part_of_board_warning(gray, spec)
    if part_warning:  # every offset would be measured against a pose whole squares off
        click.echo(f"Warning: {part_warning}", err=True)
    if pose.ambiguous:
        click.echo(
            f"Warning: the marker pose in {image} is ambiguous (two planar solutions fit almost "
            "equally), and every offset measured against it inherits that; view the marker more "
            "obliquely from the docking position or use a larger marker",
            err=True,
        )
    save_reference(output, ref)
    t_mm = ref.ca_T_m[:3, 3] * 1000
    if as_json:
        echo_json(
            {
                "output": str(output),
                "marker": ref.marker,
                "translation_mm": t_mm.tolist(),
                "rotation": ref.ca_T_m[:3, :3].tolist(),
                "reprojection_px": ref.reprojection_px,
            }
        )
        return
    distance_mm = float((t_mm**2).sum()) ** 0.5
    click.echo(
        f"{output}: {ref.marker} at {distance_mm:.1f} mm from the docking camera, "
        f"reprojection {ref.reprojection_px:.3f} px"
    )


@dock.command("offset")
@click.argument("image", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--ref",
    "ref_file",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Dock reference from 'tropha dock train'.",
)
@camera_file_option(
    required=False,
    help_text="Check that this camera (OpenCV or ROS YAML) is the one that trained the reference.",
)
@click.option(
    "--allow-reverse", is_flag=True, help="The base may drive backwards (fewer degrees of turning)."
)
@timeout_option()
@click.option("--json", "as_json", is_flag=True, help="Print JSON for scripts.")
def offset(
    image: Path,
    ref_file: Path,
    camera_file: Path | None,
    allow_reverse: bool,
    timeout_ms: float,
    as_json: bool,
) -> None:
    """Where the docking pose is from the robot that took IMAGE, and the move that gets there.

    \b
    Example:
      tropha dock offset now.png --ref dock_ref.toml --camera-file camera.yaml --json

    The offset (x, y in mm: x forward, y left; theta in degrees, counter-clockwise) is the
    docking pose in the current robot frame; the plan turns by rotate1, drives straight,
    turns by rotate2. A missing marker is a result (found: false), not an error; a search that
    ran out of --timeout-ms says so (timed_out: true).
    """
    from tropha_cli.cli.marker import echo_not_found, not_found_json
    from tropha_cli.dock.procedure.alignment import measure_offset
    from tropha_cli.dock.procedure.reference import check_camera
    from tropha_cli.dock.run.files import load_reference, read_gray_image
    from tropha_cli.vision.camera_file import load_camera_file

    ref = load_reference(ref_file)
    if camera_file is not None:
        check_camera(
            ref, load_camera_file(camera_file), str(ref_file), f"camera file {camera_file}"
        )
    gray = read_gray_image(image)
    result = measure_offset(
        gray, ref, str(image), str(ref_file), allow_reverse=allow_reverse, timeout_ms=timeout_ms
    )
    if as_json:
        echo_json(not_found_json(result.to_json(), timeout_ms))
        return
    if result.offset is None or result.plan is None:
        echo_not_found(image, f"{ref.marker} marker", result.marker, timeout_ms)
        return
    o, p = result.offset, result.plan
    if result.marker.ambiguous:
        click.echo(
            "Warning: the marker pose is ambiguous (two planar solutions fit almost equally); "
            "view the marker more obliquely or use a larger marker",
            err=True,
        )
    click.echo(f"{image}: docking pose in the robot frame")
    click.echo(f"  x       {o.x_m * 1000:9.1f} mm")
    click.echo(f"  y       {o.y_m * 1000:9.1f} mm")
    click.echo(f"  theta   {math.degrees(o.theta_rad):9.2f} deg")
    click.echo("plan")
    click.echo(f"  rotate  {math.degrees(p.rotate1_rad):9.2f} deg")
    click.echo(f"  drive   {p.straight_m * 1000:9.1f} mm")
    click.echo(f"  rotate  {math.degrees(p.rotate2_rad):9.2f} deg")


@dock.command("calibrate-mount")
@marker_motion_options(
    "The transmitter profile (its base and camera make the motions and take the pictures)."
)
@click.option(
    "-o", "out_file", type=click.Path(dir_okay=False, path_type=Path),
    help="Write the calibrated mount file here (e.g. mount.toml).",
)  # fmt: skip
@click.option("--json", "as_json", is_flag=True, help="Print JSON for scripts.")
def calibrate_mount_command(
    profile_path: Path, settings: tuple[str, ...], robot: str | None, out_file: Path | None,
    as_json: bool,
) -> None:  # fmt: skip
    """The camera mount from small turns and drives in front of a marker (hand-eye).

    \b
    Example (simulated, starting in front of the marker):
      tropha dock calibrate-mount --profile rigs/transmitter-sim.toml \\
          --set sim.start=staging -o mount.toml

    The robot must face the marker from 0.3-0.6 m; it turns +-20 deg and drives +-0.2 m.
    The mount's height (z) cannot be seen from motions on the floor: it is kept from the
    profile's mount file.
    """
    from tropha_cli.atomic import atomic_write
    from tropha_cli.dock.calibration.transmitter import run_mount_calibration
    from tropha_cli.dock.run.profile import load_transmitter_profile
    from tropha_cli.geometry.mount_file import mount_file_text

    if out_file is not None:
        check_output_path(out_file)
    result = run_mount_calibration(load_transmitter_profile(profile_path, settings), robot)
    if out_file is not None:
        with atomic_write(out_file, "w", what="mount file") as handle:
            handle.write(mount_file_text(result.mount))
    if as_json:
        echo_json(result.to_json())
        return
    j = result.to_json()
    m = j["mount"]
    click.echo(
        f"mount: x {m['x_mm']:.1f} mm, y {m['y_mm']:.1f} mm, z {m['z_mm']:.1f} mm (kept), "
        f"roll {m['roll_deg']:.2f} deg, pitch {m['pitch_deg']:.2f} deg, yaw {m['yaw_deg']:.2f} deg"
    )
    click.echo(
        f"{j['observations']} motions, residual <= {j['translation_residual_mm_max']:.1f} mm / "
        f"{j['rotation_residual_deg_max']:.2f} deg"
    )
    if out_file is not None:
        click.echo(f"wrote {out_file}")
