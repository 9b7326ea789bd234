"""The ``tropha`` command: one click group whose subcommands are imported on demand.

``tropha --help`` must start fast and must not import OpenCV, so each subcommand lives in its
own module and is only imported when it is run or its help is shown (click's LazyGroup recipe).
Modules under ``cli/`` import heavy libraries inside their command functions, never at the top.
"""

from __future__ import annotations

import importlib
import logging
import sys
from typing import Any

import click

from tropha_cli import __version__
from tropha_cli.errors import Interrupted, TrophaError

# What Ctrl-C prints, in the format of every other error (exit code: Interrupted's, 130).
INTERRUPTED_MESSAGE = "interrupted"

# name -> "module:attribute"; one line per command group.
SUBCOMMANDS: dict[str, str] = {
    "bank": "tropha_cli.cli.bank:bank",
    "base": "tropha_cli.cli.base:base",
    "calibrate": "tropha_cli.cli.calibrate:calibrate",
    "marker": "tropha_cli.cli.marker:marker",
    "dock": "tropha_cli.cli.dock:dock",
    "rig": "tropha_cli.cli.rig:rig",
    "sim": "tropha_cli.cli.sim:sim",
}


class LazyGroup(click.Group):
    """A click group that imports its subcommands only when they are needed."""

    def __init__(self, *args: Any, lazy_subcommands: dict[str, str] | None = None, **kw: Any):
        super().__init__(*args, **kw)
        self.lazy_subcommands = lazy_subcommands or {}

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*super().list_commands(ctx), *self.lazy_subcommands})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name in self.lazy_subcommands:
            module_name, attr = self.lazy_subcommands[cmd_name].split(":")
            command = getattr(importlib.import_module(module_name), attr)
            if not isinstance(command, click.Command):
                raise TypeError(f"{module_name}:{attr} is not a click command")
            return command
        return super().get_command(ctx, cmd_name)


@click.group(
    cls=LazyGroup,
    lazy_subcommands=SUBCOMMANDS,
    context_settings={"help_option_names": ["-h", "--help"]},
)
@click.version_option(__version__, prog_name="tropha")
@click.option(
    "-v",
    "--verbose",
    count=True,
    help="More log output: -v progress, -vv debug messages, -vvv also the libraries' (python-can ...).",
)
@click.option("--debug", is_flag=True, help="Show the full traceback of errors.")
@click.pass_context
def tropha(ctx: click.Context, verbose: int, debug: bool) -> None:
    """Vision-guided wireless charging between robots.

    \b
    Typical flow:
      tropha bank build IMAGES -o robots.bank   # image bank of receiver robots
      tropha bank track robots.bank a.png b.png # which robot, seen from where
      tropha calibrate *.png --cols 9 --rows 6 --square-mm 25 -o camera.yaml
      tropha marker pose shot.png --camera-file camera.yaml --marker chessboard:7x6:20
      tropha dock train dock.png ... -o dock_ref.toml   # the docking position, once
      tropha dock offset now.png --ref dock_ref.toml    # Eq. 5: where to drive
      tropha sim prepare out/world                      # a simulated world, once
      tropha dock --sim out/world                       # the whole docking procedure
      tropha dock --replay run.mcap --check             # a logged run, every decision
      tropha dock --live --profile rigs/transmitter-sim.toml   # on a robot (here: simulators)
      tropha rig sweep --rig sim --lateral -20:20:1 --yaw -30:30:5 -o run/
    """
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug
    # tropha's own loggers get -v / -vv; libraries stay at warnings until -vvv (matplotlib and
    # python-can are chatty at debug level).
    logging.basicConfig(
        level=logging.DEBUG if verbose >= 3 else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    # Without -v the package logger inherits the root's level (a test's caplog may have set it).
    own = logging.WARNING - 10 * min(verbose, 2) if verbose else logging.NOTSET
    logging.getLogger("tropha_cli").setLevel(own)


def main(argv: list[str] | None = None) -> None:
    """Run the CLI, turning user errors into ``Error: ...`` and an exit code."""
    debug = "--debug" in (argv if argv is not None else sys.argv[1:])
    try:
        # Without standalone mode click returns the code of ctx.exit(n) instead of exiting.
        code = tropha.main(args=argv, prog_name="tropha", standalone_mode=False)
    except TrophaError as err:
        if debug:
            raise
        _exit_with(err)
    except (click.exceptions.Abort, KeyboardInterrupt):
        # Click turns Ctrl-C inside a command into Abort; outside one it stays KeyboardInterrupt.
        # A command that kept something says so with its own Interrupted error (rig sweep).
        _exit_with(Interrupted(INTERRUPTED_MESSAGE))
    except click.ClickException as err:
        err.show()
        sys.exit(err.exit_code)
    except click.exceptions.Exit as err:
        sys.exit(err.exit_code)
    if isinstance(code, int) and code != 0:
        sys.exit(code)


def _exit_with(err: TrophaError) -> None:
    click.echo(f"Error: {err.message}", err=True)
    if err.hint:
        click.echo(f"Hint: {err.hint}", err=True)
    sys.exit(err.exit_code)
