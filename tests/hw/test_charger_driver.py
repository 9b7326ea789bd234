"""The CAN charger driver: DBC checks, reading, sampling, silence, and keeping up at 2000 frames/s."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from tropha_cli.errors import ChargerError, DataError
from tropha_cli.hw.charger import CanCharger, open_charger
from tropha_cli.protocols.charger_config import SignalRef
from tropha_cli.protocols.charger_frames import charger_refs, load_dbc
from tropha_cli.rig.profile import RigProfile, load_profile
from tropha_cli.sim.rig.rig import SimulatedRig

ROOT = Path(__file__).resolve().parents[2]
PROFILE = load_profile(ROOT / "rigs" / "sim.toml")


@contextmanager
def sim_charger(
    transport: str = "virtual",
    frame_period_ms: float = 10.0,
    profile: RigProfile = PROFILE,
    **charger: Any,
) -> Iterator[tuple[SimulatedRig, CanCharger]]:
    """A simulated charger node, started, and an open driver on it."""
    profile = replace(profile, sim=replace(profile.sim, frame_period_ms=frame_period_ms))
    if charger:
        profile = replace(profile, charger=replace(profile.charger, **charger))
    with SimulatedRig(profile, stage=False, charger=True, charger_transport=transport) as sim:
        cfg = replace(profile.charger, interface=transport)
        with open_charger(cfg, sim.can_channel, sim.can_options) as driver:
            yield sim, driver


def test_project_dbc_has_the_profile_signals() -> None:
    db = load_dbc(PROFILE.charger.dbc, charger_refs(PROFILE.charger))
    assert db.get_message_by_name("CHG_Status").cycle_time == 10


def test_missing_message_or_signal_is_named(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no signal 'CHG_Amps'.*charger.current") as err:
        load_dbc(PROFILE.charger.dbc, {"charger.current": SignalRef("CHG_Status", "CHG_Amps")})
    assert "CHG_Current" in (err.value.hint or "")
    with pytest.raises(DataError, match="no message 'Nope'"):
        load_dbc(PROFILE.charger.dbc, {"charger.enable": SignalRef("Nope", "X")})


def test_dbc_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.dbc"
    text = PROFILE.charger.dbc.read_text().replace(
        "SG_ CHG_Voltage : 16|16@1+", "SG_ CHG_Voltage 16|16@1+"
    )
    bad.write_text(text)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if "CHG_Voltage 16" in t)
    with pytest.raises(DataError, match=rf"bad.dbc does not parse: .*line {line}"):
        load_dbc(bad, {})


@pytest.mark.realdata
def test_real_dbcs(real_data: Path) -> None:
    can_dir = real_data / "can"
    nlg5 = load_dbc(can_dir / "brusa_nlg5" / "NLG5_BRUSA.dbc",
                    {"charger.enable": SignalRef("NLG5_CTL", "NLG5_C_C_EN"),
                     "charger.current": SignalRef("NLG5_ACT_I", "NLG5_OC_ACT")})  # fmt: skip
    assert nlg5.get_message_by_name("NLG5_CTL").frame_id == 0x618
    # overlapping "Blank" filler signals: refused by a strict load, accepted by ours
    orion = load_dbc(can_dir / "we-ev-can-dashboard" / "Orion_CANBUS.dbc", {})
    assert len(orion.messages) >= 10
    zero_ev = can_dir / "we-ev-can-dashboard" / "ZeroEvDBC_onlyBMS_DU.dbc"
    with pytest.raises(
        DataError, match=r"ZeroEvDBC_onlyBMS_DU.dbc does not parse: line \d+: unused VAL_"
    ):
        load_dbc(zero_ev, {})


def test_read_enable_and_fresh_samples() -> None:
    with sim_charger() as (sim, charger):
        first = charger.read()
        assert first.current_a == 0.0 and first.status == 0  # disabled
        charger.enable()
        time.sleep(0.05)
        start = time.time()
        samples = charger.sample(4, start)
        assert len(samples) == 4 and all(s.bus_time_s > start for s in samples)
        assert all(s.status == 1 and s.current_a > 0.3 for s in samples)
        counters = [s.counter for s in samples]
        assert counters == list(range(counters[0], counters[0] + 4))
        charger.disable()
        time.sleep(0.05)
        assert charger.sample(1)[0].current_a == 0.0
        assert charger.stats()["lost_frames"] == 0


def test_silence_is_a_timeout_naming_the_message() -> None:
    with sim_charger() as (sim, charger):
        charger.read()
        sim.node.silent = True
        time.sleep(charger.stale_s + 0.02)
        with pytest.raises(
            ChargerError, match=r"CHG_Status from the charger on virtual:.* is stale"
        ):
            charger.read()
        with pytest.raises(ChargerError, match=r"CHG_Status.*expected one every 10 ms"):
            charger.sample(3)


def test_no_charger_at_all() -> None:
    cfg = replace(PROFILE.charger, channel="nobody-here")
    with open_charger(cfg, "nobody-here") as charger:
        with pytest.raises(
            ChargerError, match="no CHG_Status frame from the charger on virtual:nobody-here"
        ):
            charger.read()


def drain(lst: Any, quiet_s: float = 0.3, limit_s: float = 5.0) -> None:
    """Wait until no frame has arrived for ``quiet_s`` (at most ``limit_s``)."""
    deadline = time.monotonic() + limit_s
    count = -1
    while lst.count != count and time.monotonic() < deadline:
        count = lst.count
        time.sleep(quiet_s)


def keep_up(transport: str, seconds: float) -> dict[str, int]:
    """Run the node at 2000 frames/s for ``seconds``; frames sent and received over one window.

    The window opens at a frame the driver received (its rolling counter says which frame of
    the node it was) and closes when the node falls silent and every frame in flight arrived:
    so "sent" and "received" count the same frames.
    """
    with sim_charger(transport, frame_period_ms=0.5) as (sim, charger):
        node, lst = sim.node, charger.listener
        assert node is not None
        first = charger.read()
        with lst.cond:
            got0, c0, sent_then = lst.count, lst.history[-1].counter, node.sent
        assert c0 is not None and first.counter is not None
        time.sleep(seconds)
        node.silent = True
        drain(lst)  # let the frames in flight arrive, however late a loaded machine makes them
        with lst.cond:
            got, last = lst.count - got0, lst.history[-1].counter
        sent_total = node.sent
        stats = charger.stats()
    # the node's index of the frame that carried counter c0 (the newest one below sent_then)
    index0 = sent_then - 1 - ((sent_then - 1 - c0) % 65536)
    return {"sent": sent_total - 1 - index0, "received": got, "lost": stats["lost_frames"],
            "decode_errors": stats["decode_errors"], "last_counter": last or 0,
            "last_sent_counter": (sent_total - 1) % 65536}  # fmt: skip


@pytest.mark.parametrize("transport", ["virtual", "slcan"])
def test_listener_keeps_up_with_2000_frames_per_second(transport: str) -> None:
    result = keep_up(transport, 3.0)
    assert result["sent"] >= 0.9 * 2000 * 3.0, result  # the node really sent at the rate
    assert result["lost"] == 0 and result["decode_errors"] == 0, result  # no gap in the counter
    assert result["received"] == result["sent"], result  # the same frames, none missing, none extra
    assert result["last_counter"] == result["last_sent_counter"]  # the last one sent arrived


@pytest.mark.slow
@pytest.mark.parametrize("transport", ["virtual", "slcan"])
def test_listener_keeps_up_for_60_s(transport: str) -> None:
    result = keep_up(transport, 60.0)
    assert result["sent"] >= 0.9 * 2000 * 60.0
    assert result["lost"] == 0 and result["received"] == result["sent"]
    assert result["last_counter"] == result["last_sent_counter"]


def test_the_window_check_sees_lost_frames(monkeypatch: pytest.MonkeyPatch) -> None:
    """The keep-up check fails when frames are lost (the old "received >= sent" did not)."""
    from tropha_cli.hw import charger as driver

    real = driver._Listener.on_message_received
    seen = {"n": 0}

    def lossy(self: Any, msg: Any) -> None:
        seen["n"] += 1
        if seen["n"] % 50 != 0:  # drop one frame in 50, as an overloaded listener would
            real(self, msg)

    monkeypatch.setattr(driver._Listener, "on_message_received", lossy)
    result = keep_up("virtual", 0.5)
    assert result["received"] < result["sent"] and result["lost"] > 0


def test_bus_error_names_the_bus_and_message() -> None:
    with sim_charger("slcan") as (sim, charger):
        charger.read()
        sim.node_server.vanish()  # the USB adapter is pulled out
        deadline = time.monotonic() + 2.0
        while charger.listener.error is None and time.monotonic() < deadline:
            time.sleep(0.01)
        with pytest.raises(
            ChargerError, match=r"CAN bus slcan:/dev/\S+ failed while reading CHG_Status"
        ):
            charger.read()


def wait_for(condition: Any, timeout_s: float = 2.0) -> bool:
    """Poll ``condition()`` until it holds or the time is up; its last value."""
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.005)
    return bool(condition())


def test_heartbeat_repeats_the_command_while_charging_and_stops_on_disable() -> None:
    with sim_charger(command_period_ms=20.0) as (sim, charger):
        node = sim.node
        assert node is not None
        charger.enable()
        assert wait_for(lambda: node.enabled)
        start = node.received
        time.sleep(0.5)
        beats = node.received - start
        assert 20 <= beats <= 30  # one command every 20 ms
        assert node.enabled and node.timeouts == 0
        charger.disable()
        assert wait_for(lambda: not node.enabled)
        after = node.received
        time.sleep(0.2)
        assert node.received == after  # no heartbeat once charging is not wanted
        assert charger.stats()["heartbeats"] >= beats - 1


def test_charger_stops_when_the_heartbeat_stops() -> None:
    """The node follows real chargers: no command for its timeout (5 heartbeats), no charging."""
    with sim_charger(command_period_ms=20.0) as (sim, charger):
        node = sim.node
        assert node is not None
        charger.enable()
        assert wait_for(lambda: charger.read().current_a > 0.3)
        charger._stop_heartbeat()  # as if tropha hung: the command is no longer repeated
        assert wait_for(lambda: not node.enabled, 1.0) and node.timeouts == 1
        assert wait_for(lambda: charger.read().current_a == 0.0)


def test_command_signals_and_enable_values_come_from_the_profile() -> None:
    with sim_charger(command={"CHG_CurrentLimit": 0.25}) as (sim, charger):
        node = sim.node
        assert node is not None
        charger.enable()
        assert wait_for(lambda: node.enabled)
        assert node.commanded == {"CHG_Enable": 1.0, "CHG_CurrentLimit": 0.25}
        charger.disable()
        assert wait_for(lambda: not node.enabled)
        assert node.commanded["CHG_Enable"] == 0.0


def test_a_value_name_the_dbc_lacks_is_named(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no value named 'broken'.*charger.status.fault") as err:
        with sim_charger(fault=("broken",)):
            pass
    assert "fault (3)" in (err.value.hint or "")
    with pytest.raises(DataError, match="no signal 'CHG_Mode'.*charger.command.CHG_Mode"):
        with sim_charger(command={"CHG_Mode": 1}):
            pass


def test_status_fault_is_a_charger_error() -> None:
    with sim_charger() as (sim, charger):
        assert sim.node is not None
        charger.enable()
        charger.read()
        sim.node.fault = True
        time.sleep(0.05)
        with pytest.raises(ChargerError, match=r"reports a fault: CHG_State = 3 \(fault\)"):
            charger.read()
        with pytest.raises(ChargerError, match="reports a fault"):
            charger.sample(2)


def test_a_dbc_without_command_cycle_time_needs_a_period(tmp_path: Path) -> None:
    dbc = tmp_path / "c.dbc"
    dbc.write_text(
        PROFILE.charger.dbc.read_text().replace('BA_ "GenMsgCycleTime" BO_ 784 100;\n', "")
    )
    with pytest.raises(DataError, match="CHG_Command has no cycle time") as err:
        with sim_charger(dbc=dbc):
            pass
    assert "command_period_ms" in (err.value.hint or "")
    with sim_charger(dbc=dbc, command_period_ms=50.0) as (_, charger):
        assert charger.command_period_s == 0.05


def test_the_receiver_batterys_state_of_charge_is_read_as_a_share() -> None:
    # The DBC's CHG_Soc is in % (0.1 % steps): the driver reads it as 0..1. A 1 mAh battery at
    # half charge fills at 0.5 A by 0.014 of a share per 0.1 s, so the reading visibly follows.
    from tropha_cli.sim.rig.battery import ReceiverBattery

    with sim_charger(battery=SignalRef("CHG_Status", "CHG_Soc")) as (sim, charger):
        sim.node.battery = ReceiverBattery(capacity_ah=0.001, share=0.5)
        assert wait_for(lambda: charger.read().battery_share == pytest.approx(0.5, abs=1e-3))
        charger.enable()
        assert wait_for(lambda: charger.read().battery_share > 0.55)
        charger.disable()
        time.sleep(0.1)
        held = sim.node.battery.share
        assert charger.read().battery_share == pytest.approx(held, abs=0.002)  # 0.1 % steps
    with sim_charger() as (sim, charger):
        assert charger.read().battery_share is None  # no battery signal in the profile
