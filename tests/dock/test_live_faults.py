"""Live docking in the loop when things go wrong: each fault ends with the wheels stopped,
the robot in Passive, the charger off and a log that reads back.

The real Create 2 driver talks to the Open Interface simulator over a pty, the real charger
driver to the charger node over SLCAN on a pty; faults are injected into the simulators while
the procedure runs (issue: live docking, section 7).
"""

from __future__ import annotations

import threading
from pathlib import Path

import pytest
from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.run import live
from tropha_cli.dock.run.dock_log import read_dock_log
from tropha_cli.dock.run.profile import load_transmitter_profile
from tropha_cli.protocols import create2_oi as oi
from tropha_cli.sim.world import docking_world as world


@pytest.fixture(scope="module")
def profile(live_profile: Path):
    return load_transmitter_profile(live_profile)


def _later(seconds: float, action) -> None:
    timer = threading.Timer(seconds, action)
    timer.daemon = True
    timer.start()


def _run(profile, tmp_path: Path, inject):
    log = tmp_path / "run.mcap"
    outcome = live.dock_live(profile, proc.ProcedureConfig(), log=log, on_command=inject)
    return outcome, log


def _assert_safe(outcome, log: Path, code: str) -> None:
    assert outcome.code == code, (outcome.code, outcome.message)
    hil = outcome.hil
    assert hil.create2.wheels_stopped, "the wheels were left turning"
    assert hil.create2.mode == oi.MODE_PASSIVE, f"the robot was left in mode {hil.create2.mode}"
    assert not hil.node.enabled, "the charger was left on"
    assert read_dock_log(log).steps[-1].command["code"] == code


def _once(condition, action):
    done: list[bool] = []

    def inject(cmd: proc.Command, hil) -> None:
        if not done and condition(cmd):
            done.append(True)
            action(hil)

    return inject


def _align_move(cmd: proc.Command) -> bool:
    return isinstance(cmd, proc.Move) and cmd.phase in (proc.ALIGN, proc.COIL_SIDE)


@pytest.mark.parametrize(
    "fault, expected",
    [
        (lambda h: h.create2.inject_bump("left"), "bump"),
        (lambda h: h.create2.inject_cliff(10), "cliff"),
        (lambda h: h.create2.inject_wheel_drop("right"), "wheel"),
        (lambda h: h.create2.drop_mode(oi.MODE_PASSIVE), "Passive"),
        (lambda h: h.create2.go_silent(None), "silent"),
    ],
    ids=["bump", "cliff", "wheel-drop", "mode-drop", "stream-silence"],
)
def test_a_base_fault_mid_move_is_a_hardware_fault_left_safe(
    profile, tmp_path, fault, expected
) -> None:
    outcome, log = _run(
        profile, tmp_path, _once(_align_move, lambda h: _later(0.3, lambda: fault(h)))
    )
    _assert_safe(outcome, log, "hardware_fault")
    assert expected.lower() in outcome.message.lower(), outcome.message


def test_corrupted_stream_bytes_are_survived(profile, tmp_path) -> None:
    outcome, log = _run(
        profile, tmp_path, _once(_align_move, lambda h: h.create2.corrupt_next_frames(30))
    )
    assert outcome.docked, outcome.message
    assert outcome.hil.create2.mode == oi.MODE_PASSIVE and not outcome.hil.node.enabled


def test_the_serial_port_vanishing_is_a_hardware_fault(profile, tmp_path) -> None:
    outcome, log = _run(profile, tmp_path, _once(_align_move, lambda h: _later(0.3, h.unplug_base)))
    assert outcome.code == "hardware_fault"
    assert not outcome.hil.node.enabled
    assert read_dock_log(log).steps[-1].command["code"] == "hardware_fault"


def test_the_camera_disconnecting_is_a_hardware_fault(profile, tmp_path) -> None:
    def unplug(hil) -> None:
        hil.world.faults = world.Faults(camera_dead=True)

    looks = _once(lambda c: isinstance(c, proc.Look) and c.phase == proc.MARKER, unplug)
    outcome, log = _run(profile, tmp_path, looks)
    _assert_safe(outcome, log, "hardware_fault")
    assert "camera" in outcome.message


def test_the_chargers_status_stopping_is_a_hardware_fault(profile, tmp_path) -> None:
    def mute(hil) -> None:
        hil.node.silent = True

    charge = _once(lambda c: isinstance(c, proc.Charge) and c.enable, mute)
    outcome, log = _run(profile, tmp_path, charge)
    _assert_safe(outcome, log, "hardware_fault")


# hold and undock come only with --charge-until / --undock (tests/dock/test_docking_sim.py)
@pytest.mark.parametrize("phase", [p for p in proc.PHASES if p not in (proc.HOLD, proc.UNDOCK)])
def test_ctrl_c_in_every_phase_leaves_everything_safe(profile, tmp_path, phase: str) -> None:
    def interrupt(cmd: proc.Command, hil) -> None:
        if cmd.phase == phase:
            raise KeyboardInterrupt

    outcome, log = _run(profile, tmp_path, interrupt)
    _assert_safe(outcome, log, "interrupted")
