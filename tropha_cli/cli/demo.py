"""``make demo``: the paper end to end in the simulated world, with the user's own commands.

``python -m tropha_cli.cli.demo OUT LOG`` prepares a world (``tropha sim prepare``), docks from a
start where the single view is ambiguous (``tropha dock --sim``: R1 seen from the side where its
twin R2 looks the same, ``tropha_cli.sim.world.demo``), writes the run's MCAP log and replays it
with ``--check``.
"""

from __future__ import annotations

import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> None:
    """The paper end to end in the simulated world: prepare, dock from an ambiguous view, replay."""
    from tropha_cli.cli import main as tropha

    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0] if args else "out/demo")
    log = Path(args[1] if len(args) > 1 else out / "demo.mcap")
    world = out / "world"
    print(f"$ tropha sim prepare {world}")
    _run(tropha, ["sim", "prepare", str(world)])
    print(
        "\nThe receiver is R1, first seen from its right side (viewpoint 0), where its twin R2 "
        "looks the same:\nthe first view cannot tell them apart, one orbit step can."
    )
    dock = [
        "dock",
        "--sim",
        str(world),
        *DEMO_TRIAL,
        "--log",
        str(log),
        "--plot",
        str(out / "run.png"),
    ]
    print(f"$ tropha {' '.join(dock)}")
    _run(tropha, dock)
    print(f"\n$ tropha dock --replay {log} --check")
    _run(tropha, ["dock", "--replay", str(log), "--check"])


# The demo's trial: R1 from its right side, 1 m away; seed 2 is one whose first view picks the
# twin R2 (README, demo).
DEMO_TRIAL = ["--robot", "R1", "--start-view", "0", "--start-distance", "1.0:1.0", "--seed", "2"]


def _run(tropha, args: list[str]) -> None:
    try:
        tropha(args)
    except SystemExit as done:
        if done.code not in (0, None):
            raise


if __name__ == "__main__":
    main()
