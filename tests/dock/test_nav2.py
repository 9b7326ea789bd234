"""tropha's results in Nav2 DockRobot's codes: every result code has one, and the runs say it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_runner import run_main

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.procedure import nav2

ROOT = Path(__file__).resolve().parents[2]


def test_every_result_code_has_a_nav2_code() -> None:
    for code in (proc.DOCKED, *proc.FAILURE_CODES):
        for phase in proc.PHASES:
            assert nav2.error_code(code, phase) in nav2.NAMES
    assert nav2.error_code("docked", proc.CHARGE) == 0
    assert nav2.error_code("recognition_failed", proc.IDENTIFY) == 901  # DOCK_NOT_IN_DB
    assert nav2.error_code("marker_not_found", proc.MARKER) == 904
    assert nav2.error_code("alignment_failed", proc.ALIGN) == 905
    assert nav2.error_code("charge_not_started", proc.CHARGE) == 906
    assert nav2.error_code("hardware_fault", proc.ALIGN) == 999


@pytest.mark.parametrize(
    ("phase", "expected"),
    [(proc.IDENTIFY, 904), (proc.COIL_SIDE, 903), (proc.MARKER, 904), (proc.ALIGN, 905),
     (proc.CHARGE, 906)],
)  # fmt: skip
def test_a_timeout_is_the_failure_of_its_phase(phase: str, expected: int) -> None:
    assert nav2.error_code("timeout", phase) == expected


def test_the_result_fields() -> None:
    ok = nav2.dock_robot_result("docked", proc.CHARGE, 1, "docked: charging at 0.5 A")
    assert ok == {"success": True, "error_code": 0, "error_name": "NONE", "num_retries": 1,
                  "error_msg": ""}  # fmt: skip
    bad = nav2.dock_robot_result("charge_not_started", proc.CHARGE, 3, "no current")
    assert not bad["success"] and bad["error_code"] == 906 and bad["error_msg"] == "no current"


def test_sim_and_replay_json_carry_them(sim_world: Path, capsys) -> None:
    args = ["dock", "--sim", str(sim_world), "--robot", "X1", "--json"]  # X1: in no bank
    code, out, _ = run_main(args, capsys)
    result = json.loads(out)["results"]
    assert code == 5 and result["code"] == "recognition_failed"
    assert result["success"] is False and result["error_code"] == 901
    assert result["error_msg"] == result["message"] and result["num_retries"] == 0
    code, out, _ = run_main(
        ["dock", "--replay", str(ROOT / "logs" / "demo.mcap"), "--json"], capsys
    )
    replayed = json.loads(out)["results"][0]
    assert (
        replayed["success"] is True and replayed["error_code"] == 0 and replayed["num_retries"] == 0
    )


def test_feedback_states_follow_the_phases_and_a_retry_is_one(
    sim_world: Path, tmp_path: Path, capsys
) -> None:
    """A run whose receiver is pushed after the alignment (push-20mm) charges nothing, backs off
    and retries: its log's commands carry Nav2's feedback states in that order, RETRY once for
    the back-off; the trace prints each change."""
    from tropha_cli.logs.mcap_log import LogReader

    log = tmp_path / "push.mcap"
    args = [
        "dock",
        "--sim",
        str(sim_world),
        "--seed",
        "3",
        "--fault",
        "push-20mm",
        "--log",
        str(log),
        "--seek-moves",  # the marker's re-alignment: the current-seeking search would find it
        "0",
    ]
    code, out, _ = run_main(args, capsys)
    assert code == 0, out
    with LogReader(log) as reader:
        events = [m.message for m in reader.messages(["/tropha/dock/event"])]
    states = [e.nav2_state for e in events if e.kind == "command"]
    assert set(states) <= set(nav2.FEEDBACK_NAMES.values())
    changes = [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]]
    assert changes[:5] == [
        "INITIAL_PERCEPTION", "NAV_TO_STAGING_POSE", "INITIAL_PERCEPTION", "CONTROLLING",
        "WAIT_FOR_CHARGE",
    ]  # fmt: skip
    assert states.count("RETRY") == 1 and "CONTROLLING" in changes[changes.index("RETRY") :]
    assert [e.nav2_state for e in events if e.kind == "result"] == [""]
    assert "Nav2 feedback RETRY" in out and "Nav2 feedback WAIT_FOR_CHARGE" in out
