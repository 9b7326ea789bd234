"""A charger is never sent a limit nobody chose, and the dry run shows every frame it would get."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_runner import run_main

from tropha_cli.errors import DataError
from tropha_cli.rig.profile import load_profile
from tropha_cli.rig.session import open_rig

ROOT = Path(__file__).resolve().parents[2]

# An Elcon/TC-style command frame (29-bit, Motorola, 0.1 per bit): max voltage, max current,
# and a control byte whose 0 starts charging; the status frame carries the output current.
ELCON_DBC = """VERSION ""

NS_ :

BS_:

BU_: BMS CHARGER

BO_ 2550588916 BMS_Command: 8 BMS
 SG_ Max_Voltage : 7|16@0+ (0.1,0) [0|1000] "V" CHARGER
 SG_ Max_Current : 23|16@0+ (0.1,0) [0|100] "A" CHARGER
 SG_ Control : 32|1@1+ (1,0) [0|1] "" CHARGER

BO_ 2566869221 Charger_Status: 8 CHARGER
 SG_ Output_Voltage : 7|16@0+ (0.1,0) [0|1000] "V" BMS
 SG_ Output_Current : 23|16@0+ (0.1,0) [0|100] "A" BMS
 SG_ Flags : 39|8@0+ (1,0) [0|255] "" BMS

BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;
BA_ "GenMsgCycleTime" BO_ 2550588916 500;
BA_ "GenMsgCycleTime" BO_ 2566869221 500;
"""

CHARGER = """
[charger]
interface = "virtual"
channel = "sim://"
dbc = "elcon.dbc"
enable = {{ message = "BMS_Command", signal = "Control", on = 0, off = 1 }}
current = {{ message = "Charger_Status", signal = "Output_Current" }}
status = {{ message = "Charger_Status", signal = "Flags", fault_mask = 0x17 }}
{command}
"""


def elcon_profile(tmp_path: Path, command: str) -> Path:
    """rigs/sim.toml with an Elcon-style [charger] table."""
    (tmp_path / "elcon.dbc").write_text(ELCON_DBC)
    text = (ROOT / "rigs" / "sim.toml").read_text()
    start, end = text.index("[charger]"), text.index("[sim]")
    path = tmp_path / "rig.toml"
    stage = text[:start].replace('dbc = "tropha_charger.dbc"', "")
    path.write_text(stage + CHARGER.format(command=command) + "\n" + text[end:])
    return path


def test_a_profile_without_the_frames_limits_is_refused_before_anything_opens(
    tmp_path: Path,
) -> None:
    profile = load_profile(elcon_profile(tmp_path, ""))
    with pytest.raises(DataError) as err, open_rig(profile):
        pytest.fail("the rig opened")  # pragma: no cover
    message = err.value.message
    assert "charger.command.Max_Voltage is not set" in message
    assert "Max_Voltage (0..1000 V)" in message and "Max_Current (0..100 A)" in message
    assert "Max_Current = ..." in (err.value.hint or "")


def test_one_limit_missing_is_named(tmp_path: Path) -> None:
    profile = load_profile(elcon_profile(tmp_path, "[charger.command]\nMax_Voltage = 4.2\n"))
    with pytest.raises(DataError, match=r"charger.command.Max_Current is not set.*1 of"):
        open_rig(profile, stage=False).__enter__()


def test_a_limit_outside_the_dbc_range_is_refused(tmp_path: Path) -> None:
    command = "[charger.command]\nMax_Voltage = 4.2\nMax_Current = 250\n"
    profile = load_profile(elcon_profile(tmp_path, command))
    with pytest.raises(DataError, match=r"Max_Current = 250 is outside .*0..100 A"):
        open_rig(profile, stage=False).__enter__()


def test_the_dry_run_prints_every_frame_without_opening_the_bus(tmp_path: Path, capsys) -> None:
    command = "[charger.command]\nMax_Voltage = 4.2\nMax_Current = 2.0\n"
    # A channel no bus could open: a dry run never tries.
    rig = elcon_profile(tmp_path, command)
    args = ["rig", "charger", "--rig", str(rig), "--dry-run", "--can-interface", "socketcan",
            "--can-channel", "no-such-can9"]  # fmt: skip
    code, out, err = run_main(args, capsys)
    assert code == 0, err
    assert "command    BMS_Command id 0x1806E5F4 (29-bit), 8 bytes, every 500 ms" in out
    # 4.2 V and 2.0 A at 0.1 per bit, big-endian; control 0 = start
    assert "on frame   [00 2a 00 14 00 00 00 00]" in out
    assert "off frame  [00 2a 00 14 01 00 00 00]" in out
    assert "Max_Voltage=4.2, Max_Current=2, Control=0" in out
    assert "limit      Max_Current = 2 A (DBC 0..100 A; charger.command.Max_Current)" in out
    assert "enable     Control: on = 0, off = 1" in out and "heartbeat  ends on disable" in out
    assert "the bus was not opened" in out
    code, out, _ = run_main([*args, "--json"], capsys)
    plan = json.loads(out)
    assert plan["dry_run"] and plan["answer"] is None
    assert plan["command"]["period_ms"] == 500 and plan["command"]["on"]["signals"]["Control"] == 0
    assert [x["signal"] for x in plan["limits"]] == ["Max_Voltage", "Max_Current"]


def test_the_dry_run_of_a_standard_frame_with_the_profiles_period(capsys) -> None:
    args = ["rig", "charger", "--rig", "sim", "--dry-run", "--set", "charger.command_period_ms=250"]
    code, out, err = run_main(args, capsys)
    assert code == 0, err
    lines = out.splitlines()
    assert (
        "command    CHG_Command id 0x310, 4 bytes, every 250 ms while charging (heartbeat)" in lines
    )
    assert "listens    CHG_Status (0x311)" in lines
    assert (
        "limit      CHG_CurrentLimit = 0.5 A (DBC 0..10 A; charger.command.CHG_CurrentLimit)"
        in lines
    )
    code, out, _ = run_main([*args, "--json"], capsys)
    plan = json.loads(out)
    assert plan["command"]["id_hex"] == "0x310" and not plan["command"]["extended_id"]
    assert plan["command"]["off"]["signals"] == {"CHG_Enable": 0.0, "CHG_CurrentLimit": 0.5}
    assert plan["limits"][0]["unit"] == "A" and plan["dbc"].endswith("tropha_charger.dbc")


def test_without_dry_run_the_charger_is_asked_and_not_enabled(capsys) -> None:
    code, out, err = run_main(["rig", "charger", "--rig", "sim", "--json"], capsys)
    assert code == 0, err
    answer = json.loads(out)["answer"]
    assert answer["current_a"] == 0.0 and answer["status_text"] == "CHG_State = 0 (off)"


def test_a_sweep_logs_the_frames_with_v(tmp_path: Path, capsys, caplog) -> None:
    args = ["-v", "rig", "sweep", "--rig", "sim", "--lateral", "0:1:1", "--yaw", "0:0:1",
            "-o", str(tmp_path / "run")]  # fmt: skip
    code, _, err = run_main(args, capsys)
    assert code == 0, err
    assert "charger on frame   [01 00 f4 01]  CHG_Enable=1, CHG_CurrentLimit=0.5" in caplog.messages
    assert any(m.startswith("charger limit      CHG_CurrentLimit = 0.5 A") for m in caplog.messages)
