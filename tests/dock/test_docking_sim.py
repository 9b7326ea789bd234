"""The whole docking procedure in the simulated world: docking, each fault, Ctrl-C in each phase.

Every fault ends with the base stopped, the charger off and a log that reads back.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.run import trials as sim_trials
from tropha_cli.dock.run.dock_log import read_dock_log
from tropha_cli.dock.run.inputs import DockInputs
from tropha_cli.sim.world import docking_world as world


@pytest.fixture(scope="module")
def loaded(sim_world: Path):
    inputs = DockInputs.from_world(sim_world)
    return inputs.context(proc.ProcedureConfig()), inputs


def _run(loaded, spec: sim_trials.TrialSpec, log: Path | None = None, on_command=None):
    context, inputs = loaded
    if on_command is None:
        outcome = sim_trials.logged_trial(spec, inputs, context, log)
    else:
        outcome = sim_trials.run_trial(spec, context, inputs.matcher(), on_command=on_command)
    return outcome, outcome.world


def _spec(
    receiver: str = "R1", seed: int = 2, faults: world.Faults = sim_trials.NO_FAULTS, view=None
):
    return sim_trials.draw_trials(1, seed, (receiver,), (0.9, 1.1), faults, view)[0]


def _assert_safe(sim: world.DockingWorld) -> None:
    assert sim.stops >= 1, "the base was not stopped"
    assert not sim.charging, "the charger was left on"


def test_seeded_trials_dock_within_the_figures(loaded) -> None:
    specs = sim_trials.draw_trials(6, 7, ("R1", "R2", "R3", "R4"))
    for spec in specs:
        result, sim = _run(loaded, spec)
        assert result.docked, (spec, result.code, result.message)
        assert result.accepted_robot == spec.receiver
        m = result.misalignment
        assert abs(m.lateral_m) <= 0.003 and abs(math.degrees(m.yaw_rad)) <= 1.5
        assert result.current_a >= 0.9 * world.CHARGER.current_limit_a
        _assert_safe(sim)


def test_the_same_seed_gives_the_same_trace(loaded) -> None:
    from tropha_cli.dock.run.trace import TraceRecorder

    traces = []
    for _ in range(2):
        lines: list[str] = []
        context, inputs = loaded
        sim_trials.run_trial(_spec(seed=4), context, inputs.matcher(), TraceRecorder(lines.append))
        traces.append(lines)
    assert traces[0] == traces[1] and len(traces[0]) > 5
    estimates = [line for line in traces[0] if "identify   estimate" in line]
    # The first estimate rests on one image; each later one says how far its images agree.
    assert "spread" not in estimates[0] and len(estimates) >= 2
    assert all(", spread " in line for line in estimates[1:]), estimates


def test_a_covered_marker_is_marker_not_found_after_a_bounded_search(
    loaded, tmp_path: Path
) -> None:
    log = tmp_path / "covered.mcap"
    result, sim = _run(loaded, _spec(faults=world.Faults(marker_covered=True)), log)
    assert result.code == "marker_not_found"
    assert result.looks <= 12
    _assert_safe(sim)
    assert read_dock_log(log).steps[-1].command["code"] == "marker_not_found"


def test_a_receiver_not_in_the_bank_fails_recognition_without_false_acceptance(
    loaded, tmp_path: Path
) -> None:
    log = tmp_path / "unknown.mcap"
    result, sim = _run(loaded, _spec("X1", seed=3), log)
    assert result.code == "recognition_failed", result.message
    assert result.accepted_robot is None
    _assert_safe(sim)
    assert read_dock_log(log).steps[-1].command["code"] == "recognition_failed"


def test_a_charger_that_never_delivers_is_charge_not_started_after_the_retries(
    loaded, tmp_path: Path
) -> None:
    log = tmp_path / "dead.mcap"
    result, sim = _run(loaded, _spec(faults=world.Faults(dead_charger=True)), log)
    assert result.code == "charge_not_started", result.message
    assert f"after {proc.ProcedureConfig().retries} retries" in result.message
    _assert_safe(sim)
    assert len(read_dock_log(log).steps) > 10


def test_a_receiver_pushed_after_alignment_is_caught_by_the_charge_check(loaded) -> None:
    """Pushed 20 mm sideways as the charger starts: the current drops; the current-seeking
    search finds it again (on the current's plateau, at >= 95 % of the peak); without the
    search, the charge check backs off and re-aligns on the marker."""
    from dataclasses import replace

    from tropha_cli.dock.procedure.current_seek import SeekConfig

    spec = _spec(faults=world.Faults(push_after_align_m=0.020))
    result, sim = _run(loaded, spec)
    assert result.docked and "current-seeking" in result.message, result.message
    assert sim._pushed and result.current_a >= 0.95 * world.CHARGER.current_limit_a
    assert abs(result.misalignment.lateral_m) <= 0.010  # not left 20 mm off
    context, inputs = loaded
    no_seek = replace(context, config=replace(context.config, seek=SeekConfig(moves=0)))
    result = sim_trials.run_trial(spec, no_seek, inputs.matcher())
    assert result.docked, result.message
    assert abs(result.misalignment.lateral_m) <= 0.003  # re-aligned after the push


def test_a_camera_that_gives_nothing_is_a_hardware_fault(loaded, tmp_path: Path) -> None:
    log = tmp_path / "nocam.mcap"
    result, sim = _run(loaded, _spec(faults=world.Faults(camera_dead=True)), log)
    assert result.code == "hardware_fault" and "camera" in result.message
    _assert_safe(sim)
    assert read_dock_log(log).steps[-1].command["code"] == "hardware_fault"


@pytest.mark.parametrize("phase", list(proc.PHASES))
def test_ctrl_c_in_every_phase_is_interrupted_with_everything_safe(loaded, phase: str) -> None:
    from dataclasses import replace

    def interrupt(cmd: proc.Command) -> None:
        if cmd.phase == phase:
            raise KeyboardInterrupt

    context, inputs = loaded
    if phase in (proc.HOLD, proc.UNDOCK):  # only reached when charging to a target
        until = proc.ChargeUntil(time_s=10.0)
        context = replace(context, config=replace(context.config, charge_until=until, undock=True))
    result, sim = _run((context, inputs), _spec(), on_command=interrupt)
    assert result.code == "interrupted", (phase, result.code, result.message)
    assert phase in result.message
    _assert_safe(sim)


def test_ctrl_c_while_charging_switches_the_charger_off(loaded, monkeypatch) -> None:
    def interrupted_read(self: world.DockingWorld) -> tuple[float, float | None]:
        assert self.charging  # the charger is on when Ctrl-C comes
        raise KeyboardInterrupt

    monkeypatch.setattr(world.DockingWorld, "charger_reading", interrupted_read)
    result, sim = _run(loaded, _spec())
    assert result.code == "interrupted" and proc.CHARGE in result.message
    _assert_safe(sim)


def test_a_trials_misalignment_is_the_worlds_truth(loaded) -> None:
    """Not a figure the procedure believes: the coils' true offset, measured in the world. A
    docked trial ends with the gap the transmitter stops at (a perfect zero would be wrong), and
    a trial that never reached the marker ends far off."""
    result, sim = _run(loaded, _spec())
    assert result.docked
    assert result.misalignment == sim.coil_misalignment()
    assert 0.003 <= result.misalignment.gap_m <= 0.007  # docking stops 5 mm short of the face
    lost, lost_sim = _run(loaded, _spec(faults=world.Faults(marker_covered=True)))
    assert lost.code == "marker_not_found" and lost.misalignment == lost_sim.coil_misalignment()
    assert lost.misalignment.gap_m > 0.1 or abs(lost.misalignment.lateral_m) > 0.05
