"""How a docking run ended, in one shape for every kind of run: simulated trials, live runs (on
real devices, or with simulators in the loop) and replays' results.

The CLI's tables, ``--json``, the summaries and the plots all read a ``DockOutcome``. What only
a simulated world knows (the trial's draw, the TRUE coil misalignment, the world itself for
pictures) is there when there is a world, and None (``null`` in JSON) when a real robot ran:
a real run has no truth, and none is made up.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.procedure.nav2 import dock_robot_result, undock_robot_result

if TYPE_CHECKING:
    from tropha_cli.dock.run.runner import RunResult
    from tropha_cli.dock.run.trials import TrialSpec
    from tropha_cli.sim.world.docking_world import CoilMisalignment


@dataclass
class DockOutcome:
    """A run's result: the procedure's answer and counts, and the world's truth where known."""

    code: str
    message: str
    phase: str  # the phase the procedure ended in
    accepted_robot: str | None
    current_a: float  # the charging current at the end (0 unless docked)
    alignment_moves: int
    moves: int
    looks: int
    duration_s: float  # on the devices' clock: simulated for --sim, the host's live
    retries: int = 0  # back-off-and-retry rounds
    trial: TrialSpec | None = None  # the simulated trial's draw
    misalignment: CoilMisalignment | None = None  # TRUE, from a simulated world
    world: Any = None  # the simulated world as the run left it (for pictures; not pickled)
    hil: Any = None  # the simulators in the loop of a live run with sim:// parts
    estimates: list[proc.Estimate] = field(default_factory=list)  # one per receiver look
    # A simulated trial's own mount calibration (--calibrate-mount): 'measured', or why it
    # failed (then it docked with the mount file's mount); None: none asked
    mount_calibration: str | None = None

    @classmethod
    def of(
        cls,
        run: RunResult,
        *,
        trial: TrialSpec | None = None,
        misalignment: CoilMisalignment | None = None,
        world: Any = None,
        mount_calibration: str | None = None,
    ) -> DockOutcome:
        """The outcome of a runner's run (its charging current kept only when it docked)."""
        state = run.state
        return cls(
            run.finish.code,
            run.finish.message,
            run.finish.phase,
            state.receiver.name if state.receiver is not None else None,
            run.current_a if run.finish.docked else 0.0,
            state.alignment_moves,
            run.moves,
            run.looks,
            run.duration_s,
            state.retries,
            trial,
            misalignment,
            world,
            estimates=list(run.estimates),
            mount_calibration=mount_calibration,
        )

    @property
    def docked(self) -> bool:
        """A success: docked (and charging), or charged and undocked."""
        return self.code in (proc.DOCKED, proc.UNDOCKED)

    @property
    def receiver(self) -> str | None:
        """The true receiver type (a simulated trial's), None when nobody knows it."""
        return self.trial.receiver if self.trial is not None and self.trial.receiver else None

    @property
    def recognition_correct(self) -> bool | None:
        """Whether the accepted type is the true one (None: nothing accepted, or no truth)."""
        if self.accepted_robot is None or self.receiver is None:
            return None
        return self.accepted_robot == self.receiver

    def without_world(self) -> DockOutcome:
        """This outcome light enough to send between processes (no world, no simulators)."""
        from dataclasses import replace

        return replace(self, world=None, hil=None)

    def to_json(self) -> dict[str, Any]:
        """The result object of ``tropha dock --json``; the same keys for every kind of run."""
        trial = self.trial
        return {
            "index": None if trial is None else trial.index,
            "seed": None if trial is None else trial.seed,
            "receiver": self.receiver,
            "start_distance_m": None if trial is None else trial.start_distance_m,
            "code": self.code,
            "message": self.message,
            "accepted_robot": self.accepted_robot,
            "misalignment": None if self.misalignment is None else self.misalignment.to_json(),
            "current_a": self.current_a,
            "alignment_moves": self.alignment_moves,
            "moves": self.moves,
            "looks": self.looks,
            "sim_time_s": self.duration_s,
            "phase": self.phase,
            "errors": None if trial is None else trial.errors.to_json(),
            "calibrate_mount": None if trial is None else trial.calibrate_mount,
            "mount_calibration": self.mount_calibration,
            # Nav2 DockRobot's result fields, for a behaviour tree that calls Nav2 docking
            **dock_robot_result(self.code, self.phase, self.retries, self.message),
            # and UndockRobot's, when the run undocked (or tried to)
            "undock": (
                undock_robot_result(self.code, self.message) if self.phase == proc.UNDOCK else None
            ),
        }
