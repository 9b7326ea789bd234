"""Open a whole rig from its profile: simulator parts if asked for, then stage and charger."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from typing import Any

from tropha_cli.hw.urls import is_simulated, simulator
from tropha_cli.rig.profile import RigProfile


@dataclass
class Rig:
    """An open rig. ``stage`` / ``charger`` are None when the command did not ask for them."""

    profile: RigProfile
    stage: Any
    charger: Any
    sim: Any  # tropha_cli.sim.rig.rig.SimulatedRig or None

    @property
    def stage_port(self) -> str:
        """The serial port actually used (a pty path when simulated)."""
        return self.stage.name if self.stage is not None else self.profile.stage.port

    @property
    def charger_where(self) -> str:
        """``interface:channel`` actually used."""
        return self.charger.where if self.charger is not None else ""


@contextmanager
def open_rig(profile: RigProfile, stage: bool = True, charger: bool = True) -> Iterator[Rig]:
    """Start what is simulated, connect to the stage and the charger; close all in reverse.

    On the way out the charger is disabled first, then any motion still going is stopped, then
    the simulator is shut down.
    """
    if charger:
        from tropha_cli.hw.charger_plan import check_charger

        check_charger(profile.charger)  # before the stage or a simulator starts
    with ExitStack() as stack:
        sim = None
        sim_stage = stage and is_simulated(profile.stage.port)
        sim_charger = charger and is_simulated(profile.charger.channel)
        if sim_stage or sim_charger:
            sim = stack.enter_context(simulator("rig")(profile, sim_stage, sim_charger))
        the_stage = None
        if stage:
            from tropha_cli.hw.grbl import open_stage

            port = sim.stage_port if sim is not None and sim_stage else None
            the_stage = stack.enter_context(open_stage(profile.stage, port))
        the_charger = None
        if charger:
            from tropha_cli.hw.charger import open_charger

            channel = sim.can_channel if sim is not None and sim_charger else None
            options = sim.can_options if sim is not None and sim_charger else None
            the_charger = stack.enter_context(open_charger(profile.charger, channel, options))
        yield Rig(profile, the_stage, the_charger, sim)
