"""``tropha sim``: prepare a simulated docking world (calibration, dock references, bank)."""

from __future__ import annotations

from pathlib import Path

import click


@click.group("sim")
def sim() -> None:
    """The simulated docking world, where the real workflow is rehearsed.

    \b
      tropha sim prepare out/world     # calibrate, train dock references, build the bank
      tropha dock --sim out/world      # then dock in it (one trial, with a trace)
      tropha dock --sim out/world --trials 200 --json
    """


@sim.command("prepare")
@click.argument("out", type=click.Path(file_okay=False, path_type=Path))
@click.option(
    "--error", "error_items", multiple=True, metavar="FIELD=VALUE",
    help="How the world's robot differs from its files in every trial (repeatable; the fields "
    "of 'tropha dock --error'): kept in world.toml, every 'tropha dock --sim' runs with it.",
)  # fmt: skip
@click.option(
    "--spread", "spread_items", multiple=True, metavar="FIELD=VALUE",
    help="Errors drawn per trial within +-VALUE around --error's (the fields of "
    "'tropha dock --spread'), kept in world.toml too.",
)  # fmt: skip
def prepare(out: Path, error_items: tuple[str, ...], spread_items: tuple[str, ...]) -> None:
    """Render and prepare a world under OUT with the user's own commands.

    Renders chessboard views and runs 'tropha calibrate', renders each receiver type at its
    docking pose and runs 'tropha dock train', renders the bank views and runs 'tropha bank
    build', then writes OUT/world.toml for 'tropha dock --sim OUT'. With --error or --spread
    the world's robot is not the one its files describe (a camera mount off by a degree, ...):
    world.toml keeps them, and every trial in the world runs as with 'tropha dock --error'.
      tropha sim prepare out/world-mount --error mount_yaw_deg=1 --spread mount_x_mm=10
    """
    from tropha_cli.cli.dock_run import _robot_errors
    from tropha_cli.sim.world.prepare import prepare as prepare_world

    _robot_errors(error_items, spread_items)  # a bad item is refused before any rendering

    def run(args: list[str]) -> None:
        click.echo(f"$ tropha {' '.join(args[:2])} ...", err=True)
        _run_tropha(args)

    say = lambda text: click.echo(text, err=True)  # noqa: E731
    path = prepare_world(out, run, say, error_items, spread_items)
    click.echo(f"world ready: {path}  (next: tropha dock --sim {out})")


def _run_tropha(args: list[str]) -> None:
    """Run one tropha command line in this process; its errors propagate as they are."""
    from tropha_cli.cli import tropha

    tropha.main(args=args, prog_name="tropha", standalone_mode=False)
