"""The charger node core and its virtual-bus adapter."""

from __future__ import annotations

import time

import can
from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture
from rig_sim_helpers import sim_profile

from tropha_cli.hw.charger import prepare_dbc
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
