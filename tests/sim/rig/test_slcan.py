"""The SLCAN (Lawicel) adapter core, and python-can's slcan interface talking to it over a pty."""

from __future__ import annotations

import time
from dataclasses import replace

import can
import pytest
from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture
from rig_sim_helpers import sim_profile

from tropha_cli.hw.charger import bus_kwargs
from tropha_cli.protocols.charger_frames import prepare_dbc
from tropha_cli.sim.pty import PtyServer
from tropha_cli.sim.rig.charger_node import ChargerNode, Frame
from tropha_cli.sim.rig.coils import ChargerModel
from tropha_cli.sim.rig.slcan import SlcanAdapter, decode_frame, encode_frame

PROFILE = sim_profile()
MODEL = ChargerModel(0.05, 0.3, 0.5, 4.2, 0.0)


def make_node(period_s: float = 0.01) -> ChargerNode:
    frames = prepare_dbc(PROFILE.charger)
    return ChargerNode(frames, PROFILE.charger, MODEL, lambda: 0.4, period_s)


def test_frame_text_round_trip() -> None:
    for frame in (
        Frame(0x311, bytes(range(8))),
        Frame(0x1806E5F4, b"\x01\x02", True),
        Frame(0x7FF, b""),
    ):
        text = encode_frame(frame).decode()
        assert text.endswith("\r")
        assert decode_frame(text[:-1]) == frame
    assert encode_frame(Frame(0x123, b"\xab")) == b"t1231AB\r"
    assert decode_frame("t12") is None and decode_frame("t1232AB") is None


def test_commands_answer_cr_or_bell() -> None:
    adapter = SlcanAdapter(make_node())
    assert adapter.feed(b"S6\r") == b"\r" and adapter.bitrate == 500_000
    assert adapter.feed(b"t3104") == b""  # incomplete: waits for CR
    assert adapter.feed(b"0100F401\r") == b"\x07"  # channel closed: error
    assert adapter.feed(b"O\r") == b"\r"
    assert adapter.feed(b"S4\r") == b"\x07"  # no bit rate change while open
    assert adapter.feed(b"t31040100F401\r") == b"z\r"
    assert adapter.node.enabled
    assert adapter.feed(b"V\r") == b"V1013\r"
    assert adapter.feed(b"X\r") == b"\x07"
    assert adapter.feed(b"C\r") == b"\r" and adapter.advance(1.0) == b""  # closed: no frames


def test_frames_flow_at_the_node_period_when_open() -> None:
    adapter = SlcanAdapter(make_node(period_s=0.01))
    adapter.feed(b"S6\rO\r")
    out = adapter.advance(0.0) + adapter.advance(0.1)
    frames = [decode_frame(t) for t in out.decode().split("\r") if t]
    assert len(frames) == 11 and all(f is not None and f.arbitration_id == 0x311 for f in frames)


def test_python_can_slcan_over_pty() -> None:
    node = make_node(period_s=0.005)
    adapter = SlcanAdapter(node)
    with PtyServer(adapter, name="slcan") as server:
        cfg = replace(PROFILE.charger, interface="slcan", bitrate=800_000)
        bus = can.Bus(**bus_kwargs(cfg, server.path), sleep_after_open=0)
        try:
            msg = bus.recv(timeout=1.0)  # frames flow only once the channel is open
            assert adapter.bitrate == 800_000  # python-can sent S7 for 750000: Lawicel S7 is 800k
            assert msg is not None and msg.arbitration_id == 0x311 and msg.dlc == 8
            bus.send(
                can.Message(arbitration_id=0x310, data=b"\x01\x00\xf4\x01", is_extended_id=False)
            )
            deadline = time.monotonic() + 1.0
            while not node.enabled and time.monotonic() < deadline:
                time.sleep(0.01)
            assert node.enabled
        finally:
            bus.shutdown()


def test_750k_is_refused_for_slcan() -> None:
    from tropha_cli.errors import InputError

    cfg = replace(PROFILE.charger, interface="slcan", bitrate=750_000)
    with pytest.raises(InputError, match="800 kbit/s"):
        bus_kwargs(cfg, "/dev/null")
