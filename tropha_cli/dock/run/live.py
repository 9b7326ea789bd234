"""Docking with a transmitter profile's devices: load its files, open its parts, run, log.

The same runner and procedure as ``--sim``; only the devices differ (``hw/transmitter.py``).
With simulated parts (hardware in the loop) the outcome carries the world's truth; on real
devices there is none, and the outcome says so (None, not NaN).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.run.outcome import DockOutcome
from tropha_cli.dock.run.profile import TransmitterProfile
from tropha_cli.dock.run.runner import Recorders, run


def dock_live(
    profile: TransmitterProfile,
    config: proc.ProcedureConfig,
    *,
    emit: Callable[[str], None] | None = None,
    log: Path | None = None,
    on_command: Callable[[proc.Command, Any], None] | None = None,
) -> DockOutcome:
    """Run the procedure on the profile's devices; the trace goes to ``emit``, the run to ``log``.

    on_command(cmd, hil): called before each command (fault tests inject faults there).
    """
    from tropha_cli.dock.run import trials as sim_trials
    from tropha_cli.dock.run.dock_log import run_log
    from tropha_cli.dock.run.inputs import DockInputs
    from tropha_cli.dock.run.trace import TraceRecorder
    from tropha_cli.dock.run.transmitter import open_transmitter

    inputs = DockInputs.from_profile(profile)
    context, perception = inputs.context(config), inputs.perception(config)
    if config.undock_only and profile.simulated_parts and profile.sim.start == "random":
        # A robot left docked: the simulated world starts with the coils face to face.
        profile = replace(profile, sim=replace(profile.sim, start="docked"))
    with open_transmitter(profile) as (devices, hil):
        truth_text = hil.world.truth_text if hil is not None else None
        trace = TraceRecorder(emit or (lambda _l: None), truth_text)
        run_info = {
            "mode": "live",
            "profile": str(profile.source),
            "simulated": ",".join(profile.simulated_parts),
        }
        truth = hil.truth if hil is not None else None
        hook = (lambda cmd: on_command(cmd, hil)) if on_command is not None else None
        with run_log(log, context, inputs.files, run_info, truth) as log_recorder:
            recorders = Recorders(trace, log_recorder)
            ran = run(context, devices, perception, recorders, on_command=hook)
        if hil is None:  # real devices: no truth
            return DockOutcome.of(ran)
        trial = sim_trials.TrialSpec(
            0, profile.sim.seed, profile.sim.receiver, hil.world.receiver_pose, hil.world.start
        )
        done = DockOutcome.of(
            ran, trial=trial, misalignment=hil.world.coil_misalignment(), world=hil.world
        )
        done.hil = hil
        return done
