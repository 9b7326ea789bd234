"""Docking: the procedure (``procedure/``, pure), its runs on devices (``run/``: simulated, live,
replayed, logged) and the calibrations of a transmitter (``calibration/``: mount, odometry,
tolerance). The layers point down: calibration -> run -> procedure (setup.cfg [importlinter])."""
