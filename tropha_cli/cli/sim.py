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
def prepare(out: Path) -> None:
    """Render and prepare a world under OUT with the user's own commands.

    Renders chessboard views and runs 'tropha calibrate', renders each receiver type at its
    docking pose and runs 'tropha dock train', renders the bank views and runs 'tropha bank
    build', then writes OUT/world.toml for 'tropha dock --sim OUT'.
    """
    from tropha_cli.sim.world.prepare import prepare as prepare_world

    def run(args: list[str]) -> None:
        click.echo(f"$ tropha {' '.join(args[:2])} ...", err=True)
        _run_tropha(args)

    path = prepare_world(out, run, lambda text: click.echo(text, err=True))
    click.echo(f"world ready: {path}  (next: tropha dock --sim {out})")


def _run_tropha(args: list[str]) -> None:
    """Run one tropha command line in this process; its errors propagate as they are."""
    from tropha_cli.cli import tropha

    tropha.main(args=args, prog_name="tropha", standalone_mode=False)
