"""The leak guard itself: it must see a bus, a serial port and a simulator thread left open."""

from __future__ import annotations

import can
import serial
from rig_leak_guard import open_resources

from tropha_cli.sim.pty import PtyServer
from tropha_cli.sim.rig.grbl import GrblSim


def test_guard_sees_open_bus_port_and_sim_thread() -> None:
    bus = can.Bus(interface="virtual", channel="leak-guard-test")
    server = PtyServer(GrblSim(), name="guard")
    server.start()
    port = serial.serial_for_url(server.path, timeout=0.01)
    try:
        found = open_resources()
        assert bus in found and port in found
        assert any(getattr(r, "name", "") == "pty-guard" for r in found)
    finally:
        bus.shutdown()
        port.close()
        server.close()
    left = open_resources()
    assert bus not in left and port not in left
    assert not any(getattr(r, "name", "") == "pty-guard" for r in left)
