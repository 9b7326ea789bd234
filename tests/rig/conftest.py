"""Rig tests: every test fails if it leaves a bus, port or simulator thread open."""

from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture
