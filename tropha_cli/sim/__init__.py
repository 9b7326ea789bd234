"""Simulators that speak the real devices' protocols: the docking world (world/: physics, the
rendered camera, the Create 2's Open Interface) and the coil rig (rig/: Grbl, the charger node,
coil physics); the pty adapter serves any byte-level simulator to a real serial driver.
``handlers`` is the table ``tropha_cli.hw.urls`` opens ``sim://`` with. Simulators import the
protocols and the computation, never the drivers, the runs or the CLI."""
