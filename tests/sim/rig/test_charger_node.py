"""The charger node core and its virtual-bus adapter."""

from __future__ import annotations

import time

import can
from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture
from rig_sim_helpers import sim_profile

from tropha_cli.protocols.charger_frames import prepare_dbc
from tropha_cli.sim.rig.charger_node import ChargerNode, Frame, VirtualBusNode
from tropha_cli.sim.rig.coils import ChargerModel

PROFILE = sim_profile()
FRAMES = prepare_dbc(PROFILE.charger)
DB = FRAMES.db
MODEL = ChargerModel(threshold_k=0.05, full_k=0.3, current_limit_a=0.5, voltage_v=4.2, noise_a=0.0)
ENABLE = DB.get_message_by_name("CHG_Command").encode({"CHG_Enable": 1, "CHG_CurrentLimit": 0.5})
DISABLE = DB.get_message_by_name("CHG_Command").encode({"CHG_Enable": 0, "CHG_CurrentLimit": 0.5})


def decode(frame: Frame) -> dict[str, float]:
    return DB.decode_message(frame.arbitration_id, frame.data, decode_choices=False)  # type: ignore[no-any-return]


def test_period_counter_and_enable() -> None:
    k = {"value": 0.2}
    node = ChargerNode(FRAMES, PROFILE.charger, MODEL, lambda: k["value"], period_s=0.01)
    frames = node.poll(0.0) + node.poll(0.0999)
    assert len(frames) == 10
    values = [decode(f) for f in frames]
    assert [v["CHG_Counter"] for v in values] == list(range(10))
    assert all(v["CHG_Current"] == 0 and v["CHG_State"] == 0 for v in values)  # disabled
    node.receive(Frame(0x310, bytes(ENABLE)))
    on = decode(node.poll(0.11)[0])
    expected = 0.5 * (0.2**2 - 0.05**2) / (0.3**2 - 0.05**2)
    assert on["CHG_State"] == 1 and abs(on["CHG_Current"] - expected) < 0.001
    k["value"] = 0.01
    assert decode(node.poll(0.12)[0])["CHG_State"] == 2  # below the coupling threshold
    node.receive(Frame(0x310, bytes(DISABLE)))
    assert not node.enabled


def test_silent_node_sends_nothing_and_catch_up_is_bounded() -> None:
    node = ChargerNode(FRAMES, PROFILE.charger, MODEL, lambda: 0.3, period_s=0.001)
    node.poll(0.0)
    assert len(node.poll(10.0)) <= 201  # a stalled adapter sends at most 0.2 s of late frames
    assert node.dropped >= 9700
    node.silent = True
    assert node.poll(10.1) == []


def test_virtual_bus_node_serves_frames_and_obeys_enable() -> None:
    node = ChargerNode(FRAMES, PROFILE.charger, MODEL, lambda: 0.3, period_s=0.002)
    with (
        VirtualBusNode(node, "test-node-1") as served,
        can.Bus(interface="virtual", channel="test-node-1") as bus,
    ):
        first = bus.recv(timeout=1.0)
        assert first is not None and first.arbitration_id == 0x311
        bus.send(can.Message(arbitration_id=0x310, data=ENABLE, is_extended_id=False))
        deadline = time.monotonic() + 1.0
        while not node.enabled and time.monotonic() < deadline:
            time.sleep(0.005)
        assert node.enabled and served.running
        for _ in range(20):  # drain frames sent before the enable took effect
            msg = bus.recv(timeout=1.0)
        assert (
            msg is not None
            and DB.decode_message(msg.arbitration_id, msg.data)["CHG_Current"] == 0.5
        )


def test_node_stops_charging_when_the_command_stops() -> None:
    node = ChargerNode(
        FRAMES, PROFILE.charger, MODEL, lambda: 0.3, period_s=0.01, command_timeout_s=0.5
    )
    node.receive(Frame(0x310, bytes(ENABLE)))
    node.poll(0.0)
    assert node.enabled
    for t in (0.2, 0.4, 0.6, 0.8):  # a command every 0.2 s keeps it charging
        node.receive(Frame(0x310, bytes(ENABLE)))
        node.poll(t)
    assert node.enabled and node.timeouts == 0
    node.poll(1.2)
    assert node.enabled  # 0.4 s since the last command: still within the timeout
    node.poll(1.35)
    assert not node.enabled and node.timeouts == 1
    assert decode(node.poll(1.4)[-1])["CHG_Current"] == 0


def test_node_follows_the_profile_values_and_frame_kind() -> None:
    from dataclasses import replace

    inverted = replace(PROFILE.charger, enable_on=0, enable_off=1)  # a charger that starts on 0
    node = ChargerNode(prepare_dbc(inverted), inverted, MODEL, lambda: 0.3, period_s=0.01)
    node.receive(Frame(0x310, bytes(DISABLE)))  # CHG_Enable = 0: start, for this charger
    assert node.enabled and node.commanded["CHG_Enable"] == 0.0
    node.receive(Frame(0x310, bytes(ENABLE), is_extended_id=True))  # another frame: 29-bit 0x310
    assert node.enabled and node.received == 1
    node.receive(Frame(0x310, b"\x01"))  # too short for CHG_Command: ignored, counted
    assert node.enabled and node.bad_frames == 1
    node.receive(Frame(0x310, bytes(ENABLE)))
    assert not node.enabled


def test_injected_fault_uses_the_dbc_value_name() -> None:
    node = ChargerNode(FRAMES, PROFILE.charger, MODEL, lambda: 0.3, period_s=0.01)
    node.fault = True
    assert decode(node.poll(0.0)[0])["CHG_State"] == 3  # VAL_ ... 3 "fault"
    node.muted.add("CHG_Status")
    assert node.poll(0.05) == []
