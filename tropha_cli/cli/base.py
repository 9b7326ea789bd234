"""``tropha base``: the transmitter base (an iRobot Create 2) by hand: status, turn, drive, move.

Click only: the driver (``tropha_cli.hw.create2``) speaks the Open Interface; it is imported
inside the commands so that ``tropha --help`` stays fast. A profile whose ``[base] port`` is
``sim://`` runs the built-in simulator on a pty.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from tropha_cli.cli.common import echo_json, marker_motion_options
from tropha_cli.errors import Interrupted


def _base_options(func: Callable[..., Any]) -> Callable[..., Any]:
    """The options every base command shares: the profile, its overrides, --json."""

    @click.option(
        "--profile", "profile_path", required=True, envvar="TROPHA_PROFILE",
        type=click.Path(path_type=Path),
        help="Profile with a [base] table (.toml), e.g. rigs/base-sim.toml. Env: TROPHA_PROFILE.",
    )  # fmt: skip
    @click.option("--port", help="Override [base] port (device, pty or pyserial URL).")
    @click.option("--set", "settings", multiple=True, metavar="FIELD=VALUE",
                  help="Override a profile field, e.g. --set base.speed_mm_s=100 (repeatable).")  # fmt: skip
    @click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from tropha_cli.hw.create2 import load_base_config, open_base

        config = load_base_config(kwargs.pop("profile_path"), kwargs.pop("settings"))
        port = kwargs.pop("port")
        as_json = kwargs.pop("as_json")
        try:
            with open_base(config, port) as base:
                moved = func(*args, base=base, **kwargs)
                status = base.status().to_dict()
        except KeyboardInterrupt:
            raise Interrupted("stopped: wheels stopped, base in Passive") from None
        _report(status, moved, as_json)

    return wrapper


def _report(status: dict[str, Any], moved: dict[str, float] | None, as_json: bool) -> None:
    if as_json:
        echo_json({"status": status, **({"moved": moved} if moved else {})})
        return
    o = status["odometry"]
    if moved:
        click.echo("moved: " + ", ".join(f"{k} {v:.1f}" for k, v in moved.items()))
    click.echo(
        f"{status['port']}: mode {status['mode']}, battery {status['voltage_v']:.2f} V "
        f"{status['current_a']:+.2f} A, {status['charge_mah']}/{status['capacity_mah']} mAh "
        f"({status['charging_state']})"
    )
    safety = [f"{k} {status[k]}" for k in ("bump", "wheel_drop", "cliff") if status[k]]
    click.echo(f"safety: {', '.join(safety) or 'clear'}")
    click.echo(
        f"odometry: x {o['x_mm']:.1f} mm, y {o['y_mm']:.1f} mm, theta {o['theta_deg']:.1f} deg"
    )
    click.echo(
        f"stream: {status['frames']} frames, {status['corrupt_frames']} corrupt; "
        f"firmware {status['firmware'] or 'not reported'}"
    )


@click.group()
def base() -> None:
    """Drive the transmitter base (iRobot Create 2) by hand, to test a new robot.

    \b
    A profile's [base] table names the serial port and the robot's constants; "sim://" runs
    the built-in Open Interface simulator:
      tropha base status --profile rigs/base-sim.toml
      tropha base turn 90 --profile rigs/base-sim.toml
      tropha base drive 200 --profile rigs/base-sim.toml
    The Open Interface has no command timeout: if tropha is killed the base keeps driving.
    """


@base.command()
@_base_options
def status(base: Any) -> None:
    """Show mode, battery, bumpers, cliffs, wheel drops and odometry."""
    return None


@base.command()
@click.argument("angle_deg", type=float)
@_base_options
def turn(base: Any, angle_deg: float) -> dict[str, float]:
    """Turn in place by ANGLE_DEG (counter-clockwise positive)."""
    base.turn(math.radians(angle_deg))
    return {"turn_deg": angle_deg}


@base.command()
@click.argument("distance_mm", type=float)
@_base_options
def drive(base: Any, distance_mm: float) -> dict[str, float]:
    """Drive DISTANCE_MM straight (negative: backwards; write '-- -50')."""
    base.drive(distance_mm / 1000)
    return {"drive_mm": distance_mm}


@base.command()
@click.argument("x_mm", type=float)
@click.argument("y_mm", type=float)
@click.argument("theta_deg", type=float, default=0.0)
@click.option("--reverse", is_flag=True, help="Allow driving backwards when it turns less.")
@_base_options
def move(base: Any, x_mm: float, y_mm: float, theta_deg: float, reverse: bool) -> dict[str, float]:
    """Move to X_MM Y_MM [THETA_DEG] in the base's own frame: rotate, go straight, rotate."""
    from tropha_cli.geometry.motion import plan_move
    from tropha_cli.geometry.transforms import Pose2D

    plan = plan_move(Pose2D(x_mm / 1000, y_mm / 1000, math.radians(theta_deg)), reverse)
    base.execute(plan)
    return {
        "rotate1_deg": math.degrees(plan.rotate1_rad),
        "straight_mm": plan.straight_m * 1000,
        "rotate2_deg": math.degrees(plan.rotate2_rad),
    }


@base.command()
@marker_motion_options(
    "The transmitter profile (base, camera, mount file), e.g. rigs/transmitter-sim.toml."
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def calibrate(
    profile_path: Path, settings: tuple[str, ...], robot: str | None, as_json: bool
) -> None:
    """The turn and distance scale factors from full turns and drives in front of a marker.

    \b
    Example (simulated, starting in front of the marker):
      tropha base calibrate --profile rigs/transmitter-sim.toml --set sim.start=staging

    Prints the corrected [base] wheel_base_mm and wheel_diameter_mm as --set lines; the
    profile is not rewritten (its comments and layout are the user's).
    """
    from tropha_cli.dock.calibration.transmitter import run_base_calibration
    from tropha_cli.dock.run.profile import load_transmitter_profile

    try:
        result = run_base_calibration(load_transmitter_profile(profile_path, settings), robot)
    except KeyboardInterrupt:
        raise Interrupted("stopped: wheels stopped, base in Passive") from None
    if as_json:
        echo_json(result.to_json())
        return
    o = result.odometry
    click.echo(
        f"turn scale {o.turn_scale:.4f} ({o.turns} turns), "
        f"distance scale {o.distance_scale:.4f} ({o.drives} drives)"
    )
    click.echo(
        f"wheel_base_mm {result.wheel_base_mm[0]:.2f} -> {result.wheel_base_mm[1]:.2f}, "
        f"wheel_diameter_mm {result.wheel_diameter_mm[0]:.3f} -> {result.wheel_diameter_mm[1]:.3f}"
    )
    click.echo("apply with: " + " ".join(f"--set {line}" for line in result.set_lines()))
