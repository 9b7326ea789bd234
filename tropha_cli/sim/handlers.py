"""The simulators that serve ``sim://`` (``tropha_cli.hw.urls`` imports this table on first use).

Each factory takes the device's configuration and gives a context manager: the simulator runs
inside it and stops on the way out. The modules load only when a simulator is asked for.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


@contextmanager
def create2(config: Any) -> Iterator[str]:
    """A Create 2 base (``[base]`` of a profile): its Open Interface on a pty; yields the path."""
    from tropha_cli.sim.pty import PtyServer
    from tropha_cli.sim.world.create2 import Create2Sim

    s = config.sim
    sim = Create2Sim(s.seed, s.slip_frac, config.sim_geometry, s.firmware_line, s.mode_offset)
    with PtyServer(sim, name="create2", time_scale=s.time_scale) as server:
        yield server.path


def rig(profile: Any, stage: bool, charger: bool) -> Any:
    """A coil rig's simulated parts (``SimulatedRig``): GRBL on a pty, the charger node on a bus."""
    from tropha_cli.sim.rig.rig import SimulatedRig

    return SimulatedRig(profile, stage=stage, charger=charger)


def transmitter(profile: Any) -> Any:
    """A docking transmitter's simulated parts (``HilWorld``): base, camera, charger in one world."""
    from tropha_cli.sim.world.hil import HilWorld

    return HilWorld(profile)


SIMULATORS = {"create2": create2, "rig": rig, "transmitter": transmitter}
