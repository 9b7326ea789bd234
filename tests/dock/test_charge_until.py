"""Charge to a target, hold it, undock (issue: dock where the current is, section 3)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
from cli_runner import run_main

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.procedure.machine import ChargeUntil
from tropha_cli.geometry.transforms import Pose2D


def _sim(sim_world: Path, capsys, *args: str) -> tuple[int, dict]:
    code, out, err = run_main(
        ["dock", "--sim", str(sim_world), "--seed", "2", "--json", *args], capsys
    )
    return code, json.loads(out)["results"] if out else {"stderr": err}


def test_charge_until_a_time_then_undock_and_the_log_replays(
    sim_world: Path, tmp_path: Path, capsys
) -> None:
    log = tmp_path / "hold.mcap"
    code, result = _sim(sim_world, capsys, "--charge-until", "30s", "--log", str(log))
    assert code == 0 and result["code"] == "undocked", result
    assert "charged" in result["message"] or "undocked" in result["message"]
    assert result["success"] and result["undock"] == {
        "success": True, "error_code": 0, "error_name": "NONE", "error_msg": ""
    }  # fmt: skip
    assert result["misalignment"]["gap_mm"] > 200  # backed off to the staging distance
    code, out, _ = run_main(["dock", "--replay", str(log), "--check"], capsys)
    assert code == 0 and "agrees" in out


def test_charge_until_a_charge_integrates_the_current(sim_world: Path, capsys) -> None:
    code, out, _ = run_main(["dock", "--sim", str(sim_world), "--seed", "2", "--charge-until",
                             "2mAh"], capsys)  # fmt: skip
    assert code == 0
    charged = [line for line in out.splitlines() if "undock: switch the charger off" in line]
    assert charged and "charged 0.002" in charged[0]  # 2 mAh at ~0.5 A: about 15 s


def test_undock_alone_from_the_dock(sim_world: Path, capsys) -> None:
    code, result = _sim(sim_world, capsys, "--undock")
    assert code == 0 and result["code"] == "undocked" and result["undock"]["success"]
    assert result["moves"] == 1  # the back-off, nothing else


def test_a_bad_target_is_refused(sim_world: Path, capsys) -> None:
    for target, says in (("soon", "not a time, a charge or a battery share"), ("120%", "at most")):
        code, _, err = run_main(["dock", "--sim", str(sim_world), "--charge-until", target], capsys)
        assert code == 2 and says in err, err


def test_charge_until_a_battery_share_reads_the_chargers_state_of_charge(
    sim_world: Path, tmp_path: Path, capsys
) -> None:
    # The world's receiver battery: 2 Ah at 30 %; 31 % is 20 mAh, about 2.4 minutes at 0.5 A.
    from tropha_cli.dock.run.dock_log import read_dock_log

    log = tmp_path / "share.mcap"
    code, result = _sim(sim_world, capsys, "--charge-until", "31%", "--log", str(log))
    assert code == 0 and result["code"] == "undocked", result
    steps = read_dock_log(log).steps
    shares = [s.observation.get("battery_share") for s in steps if s.observation]
    shares = [v for v in shares if v is not None]
    assert shares and shares[0] < 0.305 and 0.31 <= shares[-1] < 0.312  # read every 5 s
    assert "battery at 31" in json.dumps([s.command for s in steps])
    code, out, _ = run_main(["dock", "--replay", str(log), "--check"], capsys)
    assert code == 0 and "agrees" in out


def test_a_share_without_a_battery_reading_is_a_named_failure() -> None:
    config = proc.ProcedureConfig(charge_until=ChargeUntil(battery_share=0.8), undock=True)
    state = replace(_holding(config), phase=proc.CHARGE)
    _, cmd = proc._docked(state, proc.ChargerRead(0, 0.5, None), "charging at 0.500 A")
    assert isinstance(cmd, proc.Finish) and cmd.code == "no_battery_reading"
    assert "[charger] battery" in cmd.message


def _holding(config: proc.ProcedureConfig) -> proc.State:
    from dataclasses import replace

    from test_procedure import _context

    ctx = replace(_context(), config=config)
    return proc.State(
        ctx, phase=proc.HOLD, receiver=ctx.receivers[0], last_offset=Pose2D(),
        hold_start_ns=0, last_read_ns=0, phase_start_ns=0,
    )  # fmt: skip


def test_a_current_drop_while_holding_searches_on_the_current_first() -> None:
    """The receiver pushed while charging: the current drops below the target, and the hold
    hands over to the charge phase's search (then, bounded, its re-alignment); what was
    charged before counts on."""
    config = proc.ProcedureConfig(charge_until=ChargeUntil(time_s=600.0), undock=True)
    state, cmd = proc.step(_holding(config), proc.ChargerRead(5_000_000_000, 0.5))
    assert isinstance(cmd, proc.Charge) and cmd.phase == proc.HOLD
    assert state.charged_ah == pytest.approx(0.5 * 5 / 3600)
    state, cmd = proc.step(state, proc.ChargerRead(10_000_000_000, 0.1))
    assert state.phase == proc.CHARGE and isinstance(cmd, proc.Move) and "probe" in cmd.reason
    assert state.charged_ah == pytest.approx(0.5 * 5 / 3600 + 0.1 * 5 / 3600)


def test_a_charger_that_does_not_switch_off_keeps_the_robot_where_it_is() -> None:
    """Undocking moves only once the current is gone; still flowing after 2 s: a failure, in
    UndockRobot's code FAILED_TO_CONTROL, and no move."""
    from tropha_cli.dock.procedure.nav2 import undock_robot_result

    state, cmd = proc.start_undock(_holding(proc.ProcedureConfig()).context)
    assert isinstance(cmd, proc.Charge) and not cmd.enable
    t = 0
    while not isinstance(cmd, proc.Finish):
        assert not isinstance(cmd, proc.Move)
        t += 500_000_000
        state, cmd = proc.step(state, proc.ChargerRead(t, 0.3))
    assert cmd.code == "charger_not_off" and t >= 2_000_000_000
    assert undock_robot_result(cmd.code, cmd.message)["error_code"] == 905
