"""Simulators behind the same interfaces as hw/: the docking world (world/) and the coil rig (rig/);
the pty adapter beside them serves any byte-level simulator to a real serial driver."""
