"""``tropha dock``: train the docking reference, measure the docking offset and its move plan."""

from __future__ import annotations

import math
from pathlib import Path

import click

from tropha_cli.cli.common import check_output_path, echo_json
from tropha_cli.cli.marker import MARKER_HELP, camera_file_option, timeout_option, warn_if_symmetric


@click.group("dock", invoke_without_command=True)
@click.option(
    "--replay", type=click.Path(path_type=Path), help="(not available yet) Dock on a logged run."
)
@click.option("--live", is_flag=True, help="(not available yet) Dock with the real robot.")
@click.pass_context
def dock(ctx: click.Context, replay: Path | None, live: bool) -> None:
    """Coil alignment: the marker-based docking transform (paper Eq. 5) and the move plan.

    \b
      tropha dock train IMAGE --camera-file camera.yaml --marker chessboard:7x6:20 \\
          --mount mount.toml -o dock_ref.toml     # at the docking position, once
      tropha dock offset IMAGE --ref dock_ref.toml  # where the docking pose is now

    Called without a subcommand, 'tropha dock' will run the whole docking procedure
    (--replay LOG or --live); that procedure is not available yet.
    """
    if ctx.invoked_subcommand is not None:
        return
    from tropha_cli.errors import InputError

    names = ", ".join(sorted(dock.list_commands(ctx)))
    raise InputError(
        "the full docking procedure (tropha dock --replay LOG / --live) is not available yet",
        hint=f"available now: tropha dock {{{names}}}; see 'tropha dock --help'",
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
    from tropha_cli.dock.alignment import train_reference
    from tropha_cli.dock.files import read_gray_image, save_reference
    from tropha_cli.dock.mount_file import load_mount_file
    from tropha_cli.vision.camera_file import load_camera_file
    from tropha_cli.vision.marker import parse_marker_spec

    warn_if_symmetric(parse_marker_spec(marker_text))  # a bad spec fails before any file is read
    check_output_path(output, what="dock reference")
    camera = load_camera_file(camera_file)
    mount = load_mount_file(mount_file)
    gray = read_gray_image(image)
    ref, pose = train_reference(gray, marker_text, camera, mount, str(image), timeout_ms=timeout_ms)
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
    from tropha_cli.dock.alignment import measure_offset
    from tropha_cli.dock.files import load_reference, read_gray_image
    from tropha_cli.dock.reference import check_camera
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
