"""The charger driver on two real chargers' DBCs, against the simulated node reading the same DBC.

The Elcon/TC charger frames of the Orion BMS DBC (29-bit identifiers, Motorola signals, a start
value of 0 and a stop value of 1, and a status frame whose signals are all fillers named
``Blank``, so the profile defines them), and the Brusa NLG5 (Motorola signals, the status in
another message than the current). The profiles point at the shared DBCs: their licences do
not let the project ship copies.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import can
import pytest

from tropha_cli.errors import ChargerError
from tropha_cli.hw.charger import CanCharger, open_charger
from tropha_cli.rig.profile import RigProfile, load_profile
from tropha_cli.sim.rig.rig import SimulatedRig

pytestmark = pytest.mark.realdata

ROOT = Path(__file__).resolve().parents[2]

# Elcon/TC: BMS -> charger 0x1806E5F4 (bytes 0-1 max voltage, 2-3 max current, big-endian,
# 0.1 per bit; byte 4: 0 = start charging, 1 = stop); charger -> BMS 0x18FF50E5 (bytes 0-1
# output voltage, 2-3 output current, byte 4 status flags: hardware failure, over temperature,
# input voltage, starting state, communication timeout).
ELCON = """
[charger]
interface = "virtual"
channel = "sim://"
dbc = "{dbc}"
command_period_ms = 50
period_ms = 20
enable = {{ message = "MSGID_0X1806E5F4", signal = "Charge_Control", start_bit = 32, length = 1, on = 0, off = 1 }}
current = {{ message = "MSGID_0X18FF50E5", signal = "Output_Current", start_bit = 23, length = 16, byte_order = "big_endian", scale = 0.1 }}
voltage = {{ message = "MSGID_0X18FF50E5", signal = "Output_Voltage", start_bit = 7, length = 16, byte_order = "big_endian", scale = 0.1 }}
status = {{ message = "MSGID_0X18FF50E5", signal = "Status_Flags", start_bit = 39, length = 8, byte_order = "big_endian", fault_mask = 0x17 }}

[charger.command]
Pack_CCL = 2.0
Maximum_Cell_Voltage = 4.2
"""

NLG5 = """
[charger]
interface = "virtual"
channel = "sim://"
dbc = "{dbc}"
command_period_ms = 100                 # the NLG5 times out after 300 ms without NLG5_CTL
period_ms = 20
enable = {{ message = "NLG5_CTL", signal = "NLG5_C_C_EN" }}
current = {{ message = "NLG5_ACT_I", signal = "NLG5_OC_ACT" }}
voltage = {{ message = "NLG5_ACT_I", signal = "NLG5_OV_ACT" }}
status = {{ message = "NLG5_ST", signal = "NLG5_S_ERR", fault = [1] }}

[charger.command]
NLG5_MC_MAX = 16.0
NLG5_OV_COM = 54.6
NLG5_OC_COM = 2.0
"""


def profile_for(tmp_path: Path, charger: str, dbc: Path) -> RigProfile:
    """rigs/sim.toml with its [charger] table replaced (the DBC stays where it is)."""
    text = (ROOT / "rigs" / "sim.toml").read_text()
    start, end = text.index("[charger]"), text.index("[sim]")
    path = tmp_path / "rig.toml"
    path.write_text(text[:start] + charger.format(dbc=dbc.as_posix()) + "\n" + text[end:])
    return load_profile(path)


@contextmanager
def charging(profile: RigProfile) -> Iterator[tuple[SimulatedRig, CanCharger, can.BusABC]]:
    """The simulated node, the driver, and a third node on the bus that watches the frames."""
    with SimulatedRig(profile, stage=False, charger=True) as sim:
        with can.Bus(interface="virtual", channel=sim.can_channel) as spy:
            with open_charger(profile.charger, sim.can_channel) as charger:
                yield sim, charger, spy


def frames_of(spy: can.BusABC, arbitration_id: int, within_s: float = 0.5) -> list[can.Message]:
    """Frames with this identifier seen on the bus within ``within_s``."""
    out, deadline = [], time.monotonic() + within_s
    while time.monotonic() < deadline:
        msg = spy.recv(timeout=0.05)
        if msg is not None and msg.arbitration_id == arbitration_id:
            out.append(msg)
    return out


def wait_current(charger: CanCharger, above: bool, timeout_s: float = 2.0) -> float:
    deadline = time.monotonic() + timeout_s
    while True:
        current = charger.read().current_a
        if (current > 0.1) == above or time.monotonic() > deadline:
            return current
        time.sleep(0.02)


def start_charging(sim: SimulatedRig, charger: CanCharger) -> None:
    """Enable from an idle charger and see the simulated receiver's current come."""
    assert sim.node is not None and charger.read().current_a == 0.0
    charger.enable()
    assert wait_current(charger, above=True) == pytest.approx(0.5, abs=0.05)


def fault_is_an_error(sim: SimulatedRig, charger: CanCharger, status: str) -> None:
    """The node's status says fault: reading the charger is a ChargerError quoting it."""
    assert sim.node is not None
    sim.node.fault = True
    time.sleep(0.1)
    with pytest.raises(ChargerError, match=f"reports a fault: {status}"):
        charger.read()


def test_elcon_charger_of_the_orion_dbc(real_data: Path, tmp_path: Path) -> None:
    dbc = real_data / "can" / "we-ev-can-dashboard" / "Orion_CANBUS.dbc"
    profile = profile_for(tmp_path, ELCON, dbc)
    with charging(profile) as (sim, charger, spy):
        start_charging(sim, charger)
        commands = frames_of(spy, 0x1806E5F4, 0.3)
        assert len(commands) >= 4 and all(m.is_extended_id for m in commands)  # 29-bit, 50 ms
        data = commands[-1].data
        assert data[4] & 1 == 0  # start = 0 (Elcon)
        assert int.from_bytes(data[2:4], "big") == 20  # 2.0 A at 0.1 A/bit, Motorola order
        assert int.from_bytes(data[0:2], "big") == round(4.2 / 0.001388888888888889)
        status = frames_of(spy, 0x18FF50E5, 0.1)
        assert status and status[-1].is_extended_id
        assert int.from_bytes(status[-1].data[2:4], "big") == 5  # 0.5 A, big-endian
        reading = charger.read()
        assert reading.voltage_v == pytest.approx(4.2) and reading.status == 0
        charger.disable()
        assert wait_current(charger, above=False) == 0.0
        after = [m.data[4] & 1 for m in frames_of(spy, 0x1806E5F4, 0.3)]
        assert (
            after[-1:] == [1] and after.index(1) == len(after) - 1
        )  # one stop, no heartbeat after
        assert sim.node.commanded["Charge_Control"] == 1.0  # stop = 1
        fault_is_an_error(sim, charger, "Status_Flags = 1")  # hardware failure flag (bit 0)


def test_brusa_nlg5(real_data: Path, tmp_path: Path) -> None:
    dbc = real_data / "can" / "brusa_nlg5" / "NLG5_BRUSA.dbc"
    profile = profile_for(tmp_path, NLG5, dbc)
    with charging(profile) as (sim, charger, spy):
        start_charging(sim, charger)
        commands = frames_of(spy, 0x618, 0.35)
        assert 2 <= len(commands) <= 5 and not commands[-1].is_extended_id  # every 100 ms
        data = commands[-1].data
        assert data[0] & 0x80  # NLG5_C_C_EN: bit 7 of byte 0 (Motorola start bit 7)
        assert int.from_bytes(data[1:3], "big") == 160  # NLG5_MC_MAX 16.0 A at 0.1 A/bit
        assert int.from_bytes(data[3:5], "big") == 546  # NLG5_OV_COM 54.6 V
        assert int.from_bytes(data[5:7], "big") == 20  # NLG5_OC_COM 2.0 A
        assert frames_of(spy, 0x610, 0.1)  # NLG5_ST, the status, comes in its own frame
        assert sim.node.commanded["NLG5_MC_MAX"] == pytest.approx(16.0)
        charger.disable()
        assert wait_current(charger, above=False) == 0.0
        assert not sim.node.enabled and sim.node.commanded["NLG5_C_C_EN"] == 0.0
        fault_is_an_error(sim, charger, "NLG5_S_ERR = 1")


def test_nlg5_status_frames_that_stop_are_a_fault(real_data: Path, tmp_path: Path) -> None:
    dbc = real_data / "can" / "brusa_nlg5" / "NLG5_BRUSA.dbc"
    profile = profile_for(tmp_path, NLG5, dbc)
    with charging(profile) as (sim, charger, _):
        assert sim.node is not None
        charger.enable()
        wait_current(charger, above=True)
        sim.node.muted.add("NLG5_ST")  # the current keeps coming, the status does not
        time.sleep(charger.stale_s + 0.05)
        with pytest.raises(ChargerError, match="NLG5_ST from the charger on virtual:.* is stale"):
            charger.read()


def test_elcon_through_slcan_pty(real_data: Path, tmp_path: Path) -> None:
    """29-bit frames through the SLCAN adapter (``T`` commands) and python-can's slcan driver."""
    dbc = real_data / "can" / "we-ev-can-dashboard" / "Orion_CANBUS.dbc"
    profile = profile_for(tmp_path, ELCON, dbc)
    profile = replace(profile, charger=replace(profile.charger, interface="slcan"))
    with SimulatedRig(profile, stage=False, charger=True) as sim:
        with open_charger(profile.charger, sim.can_channel, sim.can_options) as charger:
            assert sim.node is not None
            charger.enable()
            assert wait_current(charger, above=True) == pytest.approx(0.5, abs=0.05)
            assert sim.node.enabled and sim.node.commanded["Pack_CCL"] == pytest.approx(2.0)
            charger.disable()
            assert wait_current(charger, above=False) == 0.0
