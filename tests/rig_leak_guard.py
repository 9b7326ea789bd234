"""A guard that fails a test which leaves a CAN bus, serial port or simulator thread open.

Imported by the rig tests' conftest files and test modules (python-can's test suite does the
same for buses). Buses and ports are found among live objects; simulator threads by name.
"""

from __future__ import annotations

import gc
import threading
from collections.abc import Iterator

import pytest

SIM_THREAD_PREFIXES = ("pty-", "charger-node")


def open_resources() -> list[object]:
    """Buses not shut down, serial ports still open, simulator threads still running."""
    import can
    import serial

    found: list[object] = []
    for obj in gc.get_objects():
        try:
            if isinstance(obj, can.BusABC) and not getattr(obj, "_is_shutdown", True):
                found.append(obj)
            elif isinstance(obj, serial.SerialBase) and obj.is_open:
                found.append(obj)
        except ReferenceError:
            continue
    found += [t for t in threading.enumerate() if t.name.startswith(SIM_THREAD_PREFIXES)]
    return found


@pytest.fixture(autouse=True)
def no_open_ports() -> Iterator[None]:
    """Fail the test if it leaves a bus, port or simulator thread open (and close them)."""
    before = {id(r) for r in open_resources()}
    yield
    leaked = [r for r in open_resources() if id(r) not in before]
    for resource in leaked:
        shutdown = getattr(resource, "shutdown", None) or getattr(resource, "close", None)
        if callable(shutdown):
            try:
                shutdown()
            except Exception:
                pass
    if leaked:
        pytest.fail(f"test left open: {leaked}")
