"""The simulated rig: GRBL core on a pty, charger node on a virtual bus or an SLCAN pty, coil physics.

Started through ``tropha_cli.hw.urls`` (``sim/handlers.py``) whenever a rig profile's
``[stage] port`` or ``[charger] channel`` is ``sim://`` (decision: the marker sits where the real device name would,
so ``--stage-port /dev/ttyACM0`` swaps in the real stage and keeps the rest simulated), and by
``tropha rig sim`` standalone. The charger current follows the coupling of the coils at the
simulated stage's pose.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

from tropha_cli.geometry.coil_pose import Pose
from tropha_cli.sim.pty import PtyServer
from tropha_cli.sim.rig.charger_node import ChargerNode, VirtualBusNode
from tropha_cli.sim.rig.coils import ChargerModel, CoilGeometry, CoilPair
from tropha_cli.sim.rig.grbl import GrblSettings, GrblSim
from tropha_cli.sim.rig.slcan import SlcanAdapter

DEFAULT_POSE: Pose = {"lateral_mm": 0.0, "yaw_deg": 0.0, "gap_mm": 5.0}  # where nothing moves a dof
DEFAULT_FRAME_PERIOD_MS = 10.0  # when neither the profile nor the DBC gives a period
POSE_QUANTUM = 0.05  # mm or degrees: poses closer than this share one physics evaluation
_channels = itertools.count(1)


def coil_pair(profile: Any) -> CoilPair:
    """The coil pair of the profile's ``[sim]`` section, in SI units."""
    s = profile.sim

    def geom(c: Any) -> CoilGeometry:
        return CoilGeometry(
            c.turns, c.inner_radius_mm / 1000, c.outer_radius_mm / 1000, c.layers, c.layer_pitch_mm / 1000,
            c.wire_radius_mm / 1000,
        )  # fmt: skip

    return CoilPair(geom(s.tx), geom(s.rx), s.pivot_mm / 1000)


class SimulatedRig:
    """The simulator parts a profile asks for; ``stage_port`` / ``can_channel`` say where they are.

    ``profile`` is a rig profile (``tropha_cli.rig.profile.RigProfile``: its ``stage``, ``charger``
    and ``sim`` tables), read by attribute: the simulators sit below the rig's code and import
    only the protocols and the computation they share with it.

    Building one loads the DBC and makes the protocol cores (anything that can fail); the ptys
    and the bus exist only between ``start()`` (or ``with``) and ``close()``.
    """

    def __init__(
        self,
        profile: Any,
        stage: bool,
        charger: bool,
        charger_transport: str | None = None,
        boot_alarm: bool | None = None,
    ) -> None:
        self.profile = profile
        sim = profile.sim
        want_stage, want_charger = stage, charger
        self.transport = charger_transport or (
            "slcan" if profile.charger.interface == "slcan" else "virtual"
        )
        self.pair = coil_pair(profile)
        self.model = ChargerModel(
            sim.threshold_k, sim.full_k, sim.current_limit_a, sim.voltage_v, sim.noise_a
        )
        self._k_cache: dict[tuple[int, int, int], float] = {}
        self.grbl: GrblSim | None = None
        self.grbl_server: PtyServer | None = None
        self.node: ChargerNode | None = None
        self.node_server: VirtualBusNode | PtyServer | None = None
        self.slcan: SlcanAdapter | None = None
        self.stage_port: str | None = None
        self.can_channel: str | None = None
        self.can_options: dict[str, Any] = {}
        # Everything that can fail (the DBC above all) happens here, before any pty or bus
        # exists; start() opens them and closes what it opened if anything goes wrong.
        if want_stage:
            self.grbl = GrblSim(
                self._grbl_settings(),
                position=self._boot_position(),
                line_noise=sim.line_noise,
                noise_seed=sim.seed,
            )
            if boot_alarm if boot_alarm is not None else sim.boot_alarm:
                self.grbl.position[:] = [0.0, 0.0, 0.0]
            else:
                self.grbl.feed(b"$X\n")  # booted as if homed: position known, not locked
            self.grbl.advance(0.0)  # the boot output is dropped; the driver resets on connect
        if want_charger:
            from tropha_cli.protocols.charger_frames import prepare_dbc

            frames = prepare_dbc(profile.charger)
            self.node = ChargerNode(
                frames,
                profile.charger,
                self.model,
                self.coupling,
                self._frame_period_s(frames.current),
                seed=sim.seed,
                command_timeout_s=self._command_timeout_s(frames.command),
            )
            if self.transport == "slcan":
                self.slcan = SlcanAdapter(self.node)
                self.can_options = {"sleep_after_open": 0.0}

    def __enter__(self) -> SimulatedRig:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Open the ptys and buses and start serving; on any failure close what was opened."""
        try:
            if self.grbl is not None:
                self.grbl_server = PtyServer(
                    self.grbl, name="grbl", time_scale=self.profile.sim.time_scale
                )
                self.stage_port = self.grbl_server.path
                self.grbl_server.start()
            if self.node is not None:
                if self.slcan is not None:
                    server = PtyServer(self.slcan, name="slcan", time_scale=1.0)
                    self.node_server = server
                    self.can_channel = server.path
                    server.start()
                else:
                    channel = f"tropha-sim-{next(_channels)}"
                    self.node_server = VirtualBusNode(self.node, channel)
                    self.can_channel = channel
                    self.node_server.__enter__()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Stop serving and release ptys and buses (safe to call twice, or after a failed start)."""
        node_server, self.node_server = self.node_server, None
        grbl_server, self.grbl_server = self.grbl_server, None
        try:
            if node_server is not None:
                node_server.close()
        finally:
            if grbl_server is not None:
                grbl_server.close()

    def _frame_period_s(self, status: Any) -> float:
        """The status frame period: [sim] frame_period_ms, else the DBC's cycle time, else 10 ms."""
        if self.profile.sim.frame_period_ms is not None:
            return self.profile.sim.frame_period_ms / 1000
        if self.profile.charger.period_ms is not None:
            return self.profile.charger.period_ms / 1000
        return (status.cycle_time or DEFAULT_FRAME_PERIOD_MS) / 1000

    def _command_timeout_s(self, command: Any) -> float | None:
        """How long the node charges without a command: [sim] command_timeout_ms, else 5 heartbeats."""
        if self.profile.sim.command_timeout_ms is not None:
            return self.profile.sim.command_timeout_ms / 1000
        period_ms = self.profile.charger.command_period_ms or command.cycle_time
        return None if not period_ms else 5 * period_ms / 1000

    def _grbl_settings(self) -> GrblSettings:
        s = self.profile.sim
        travel = [100.0, 100.0, 100.0]
        inside = True
        for axis in self.profile.stage.axes.values():
            idx = "XYZ".index(axis.axis)
            ends = (axis.to_machine(axis.min), axis.to_machine(axis.max))
            travel[idx] = max(travel[idx], math.ceil(-min(ends)) + 1.0)
            inside = inside and max(ends) <= 0.0
        return GrblSettings(
            soft_limits=inside,  # Grbl's soft limits assume machine space 0 .. -travel
            homing=self.profile.stage.homing,
            max_rate_mm_min=(s.max_rate_mm_min,) * 3,
            accel_mm_s2=(s.accel_mm_s2,) * 3,
            max_travel_mm=(travel[0], travel[1], travel[2]),
        )

    def _boot_position(self) -> list[float]:
        pos = [-1.0, -1.0, -1.0]  # homed: each axis pulled off its switch ($27)
        park = {**DEFAULT_POSE, **self.profile.stage.park}
        for dof, axis in self.profile.stage.axes.items():
            value = min(max(park.get(dof, 0.0), axis.min), axis.max)
            pos["XYZ".index(axis.axis)] = axis.to_machine(value)
        return pos

    def pose(self) -> Pose:
        """The receiver's pose now: from the simulated stage, else fixed values."""
        pose = {**DEFAULT_POSE, **self.profile.stage.park, **self.profile.stage.fixed}
        if self.grbl is not None:
            position = list(self.grbl.position)
            for dof, axis in self.profile.stage.axes.items():
                pose[dof] = axis.from_machine(position["XYZ".index(axis.axis)])
        return pose

    def coupling(self) -> float:
        """Coupling factor of the coil pair at the current pose (cached on a fine grid)."""
        return self._coupling_at(self.pose())

    def warm(self, poses: list[Pose]) -> None:
        """Evaluate the physics for these poses now, so the node need not pause for it later."""
        for pose in poses:
            self._coupling_at({**DEFAULT_POSE, **self.profile.stage.fixed, **pose})

    def _coupling_at(self, pose: Pose) -> float:
        key = (
            round(pose["lateral_mm"] / POSE_QUANTUM),
            round(pose["gap_mm"] / POSE_QUANTUM),
            round(pose["yaw_deg"] / POSE_QUANTUM),
        )
        k = self._k_cache.get(key)
        if k is None:
            lateral, gap, yaw = (v * POSE_QUANTUM for v in key)
            k = self.pair.coupling(lateral / 1000, gap / 1000, math.radians(yaw))
            self._k_cache[key] = k
        return k

    def expected_current_a(self, pose: Pose) -> float:
        """Noise-free charger current at a pose (what a sweep should measure, for tests)."""
        k = self.pair.coupling(
            pose["lateral_mm"] / 1000, pose["gap_mm"] / 1000, math.radians(pose["yaw_deg"])
        )
        return self.model.current_a(k, True, 0.0)[0]
