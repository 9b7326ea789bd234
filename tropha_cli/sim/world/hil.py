"""Hardware in the loop: the simulated world behind the real drivers, over real ptys.

For a transmitter profile whose parts say ``sim://`` (started through ``tropha_cli.hw.urls``):
the Create 2 simulator (the Open Interface byte for byte) on a pty, driven by the real Create 2 driver; the world's rendered
camera at the pose that simulator reaches; the charger node behind an SLCAN adapter on a pty,
talked to by python-can's ``slcan`` interface, its current from the coil physics at the TRUE
misalignment between the simulated robots. Nothing here is a mock: each simulator speaks the
protocol the real device speaks, so swapping one field of the profile swaps in the device.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from tropha_cli.errors import InputError
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.sim.pty import PtyServer
from tropha_cli.sim.world import docking_world as world
from tropha_cli.sim.world.create2 import STOP_RAMP_S, Create2Sim

# Where "[sim] start = 'staging'" puts the transmitter: this far back from its docking pose.
STAGING_STANDOFF_M = 0.4


class HilWorld:
    """The simulators a transmitter profile asks for; a context manager that serves them.

    ``profile`` is a transmitter profile (``tropha_cli.dock.run.profile.TransmitterProfile``),
    read by attribute (``simulated_parts``, ``base``, ``charger``, ``sim``): the simulators sit
    below the docking code and do not import it.
    """

    def __init__(self, profile: Any) -> None:
        self.profile = profile
        sim = profile.sim
        try:
            receiver = world.build_receiver(sim.receiver)
        except KeyError as err:
            raise InputError(
                f"[sim] receiver {sim.receiver!r} is not a receiver of the simulated world",
                hint=f"choose from {', '.join(s.name for s in world.RECEIVERS)}",
            ) from err
        rng = np.random.default_rng([sim.seed, 7])
        view = sim.start_view_deg
        name, receiver_pose, start = world.random_trial(
            rng, (sim.receiver,), (sim.start_distance_m, sim.start_distance_m), view
        )
        if sim.start == "staging":
            start = receiver_pose.compose(world.dock_pose(receiver, STAGING_STANDOFF_M))
        elif sim.start == "docked":
            start = receiver_pose.compose(world.dock_pose(receiver))
        self.create2: Create2Sim | None = None
        if "base" in profile.simulated_parts:
            b = profile.base
            self.create2 = Create2Sim(b.sim.seed, b.sim.slip_frac, b.sim_geometry)
        pose_source = self._create2_pose if self.create2 is not None else None
        self.world = world.DockingWorld(
            receiver, receiver_pose, start, sim.seed, pose_source=pose_source, clock=time.time_ns
        )
        self.node: Any = None
        self.slcan: Any = None
        if "charger" in profile.simulated_parts:
            from tropha_cli.protocols.charger_frames import prepare_dbc
            from tropha_cli.sim.rig.charger_node import ChargerNode
            from tropha_cli.sim.rig.slcan import SlcanAdapter

            frames = prepare_dbc(profile.charger)
            period_s = (profile.charger.period_ms or frames.current.cycle_time or 10.0) / 1000
            command_ms = profile.charger.command_period_ms or frames.command.cycle_time
            self.node = ChargerNode(
                frames,
                profile.charger,
                world.CHARGER,
                self.world.coupling,
                period_s,
                seed=sim.seed,
                command_timeout_s=None if not command_ms else 5 * command_ms / 1000,
                battery=self.world.battery,
            )
            self.slcan = SlcanAdapter(self.node)
        self._servers: list[PtyServer] = []
        self.base_port: str | None = None
        self.can_channel: str | None = None
        self.can_options: dict[str, Any] = {}

    def _create2_pose(self) -> Pose2D:
        sim = self.create2
        assert sim is not None
        return Pose2D(sim.x_m, sim.y_m, math.remainder(sim.theta_rad, 2 * math.pi))

    def __enter__(self) -> HilWorld:
        try:
            if self.create2 is not None:
                server = PtyServer(
                    self.create2,
                    name="create2",
                    time_scale=self.profile.base.sim.time_scale,
                    settle_s=STOP_RAMP_S,  # a stop sent just before the close still takes effect
                )
                self._servers.append(server)
                self.base_port = server.path
                server.start()
            if self.slcan is not None:
                server = PtyServer(self.slcan, name="slcan", time_scale=1.0)
                self._servers.append(server)
                self.can_channel = server.path
                self.can_options = {"sleep_after_open": 0.0}
                server.start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop serving (safe to call twice)."""
        servers, self._servers = self._servers, []
        for server in reversed(servers):
            server.close()

    def unplug_base(self) -> None:
        """Fault injection: the base's serial port vanishes (its pty is closed under the driver)."""
        if self.create2 is not None and self._servers:
            self._servers[0].vanish()

    def truth(self) -> tuple[Pose2D, Pose2D]:
        """The true transmitter and receiver poses (for the log)."""
        return self.world.transmitter_pose, self.world.receiver_pose
