"""Docking with a transmitter profile's devices: load its files, open its parts, run, log.

The same runner and procedure as ``--sim``; only the devices differ (``hw/transmitter.py``).
With simulated parts (hardware in the loop) the result carries the world's truth.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.run.profile import TransmitterProfile
from tropha_cli.dock.run.runner import Perception, Recorders, run
from tropha_cli.errors import DataError
from tropha_cli.geometry.transforms import Pose2D


@dataclass
class LiveOutcome:
    """A live run's result (as a one-trial result), its world (in the loop) and estimates."""

    result: Any  # sim.world.trials.TrialResult
    world: Any = None  # the HIL world, when parts were simulated
    hil: Any = None
    estimates: list[proc.Estimate] = field(default_factory=list)


def load_context(
    profile: TransmitterProfile, config: proc.ProcedureConfig
) -> tuple[proc.Context, Perception]:
    """The procedure's context and perception from the profile's files; DataError naming them."""
    from tropha_cli.bank.scoring import BankMatcher
    from tropha_cli.bank.store import load_bank
    from tropha_cli.dock.run.files import load_reference
    from tropha_cli.dock.run.setup import make_context
    from tropha_cli.geometry.mount_file import load_mount_file
    from tropha_cli.vision.camera_file import load_camera_file

    for role, path in profile.input_files().items():
        if not path.is_file():
            raise DataError(
                f"{profile.source}: the {role} file {path} does not exist",
                hint="for rigs/transmitter-sim.toml run 'tropha sim prepare out/demo/world' "
                "(or 'make demo') first; else fix the path in the profile",
            )
    bank = load_bank(profile.dock.bank)
    references = {name: load_reference(path) for name, path in profile.dock.refs.items()}
    camera = load_camera_file(profile.camera.camera_file)
    mount = load_mount_file(profile.camera.mount_file)
    context = make_context(
        bank, str(profile.dock.bank), references, camera, mount, profile.dock.coil_x_m,
        profile.dock.gap_m, config,
    )  # fmt: skip
    return context, Perception.of(BankMatcher(bank), config)


def dock_live(
    profile: TransmitterProfile,
    config: proc.ProcedureConfig,
    *,
    emit: Callable[[str], None] | None = None,
    log: Path | None = None,
    on_command: Callable[[proc.Command, Any], None] | None = None,
) -> LiveOutcome:
    """Run the procedure on the profile's devices; the trace goes to ``emit``, the run to ``log``.

    on_command(cmd, hil): called before each command (fault tests inject faults there).
    """
    from tropha_cli.dock.run import trials as sim_trials
    from tropha_cli.dock.run.dock_log import run_log
    from tropha_cli.dock.run.trace import TraceRecorder
    from tropha_cli.dock.run.transmitter import open_transmitter
    from tropha_cli.dock.run.world_file import sha256_of
    from tropha_cli.sim.world.docking_world import CoilMisalignment

    context, perception = load_context(profile, config)
    with open_transmitter(profile) as (devices, hil):
        truth_text = hil.world.truth_text if hil is not None else None
        trace = TraceRecorder(emit or (lambda _l: None), truth_text)
        inputs = {role: (path, sha256_of(path)) for role, path in profile.input_files().items()}
        run_info = {
            "mode": "live",
            "profile": str(profile.source),
            "simulated": ",".join(profile.simulated_parts),
        }
        truth = hil.truth if hil is not None else None
        hook = (lambda cmd: on_command(cmd, hil)) if on_command is not None else None
        with run_log(log, context, inputs, run_info, truth) as log_recorder:
            recorders = Recorders(trace, log_recorder)
            outcome = run(context, devices, perception, recorders, on_command=hook)
        nan = math.nan
        misalignment = (
            hil.world.coil_misalignment() if hil is not None else CoilMisalignment(nan, nan, nan)
        )
        spec = sim_trials.TrialSpec(
            0,
            profile.sim.seed,
            profile.sim.receiver if hil is not None else "",
            hil.world.receiver_pose if hil is not None else Pose2D(),
            hil.world.start if hil is not None else Pose2D(),
        )
    state = outcome.state
    result = sim_trials.TrialResult(
        spec,
        outcome.finish.code,
        outcome.finish.message,
        state.receiver.name if state.receiver is not None else None,
        misalignment,
        outcome.current_a if outcome.finish.docked else 0.0,
        state.alignment_moves,
        outcome.moves,
        outcome.looks,
        outcome.duration_s,
        phase=outcome.finish.phase,
        retries=state.retries,
    )
    return LiveOutcome(result, hil.world if hil is not None else None, hil, trace.estimates)
