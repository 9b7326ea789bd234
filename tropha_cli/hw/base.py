"""The transmitter base as the docking procedure sees it: turn in place, drive straight, odometry.

A narrow protocol: the simulated world's base
(``tropha_cli.sim.world.base.SimBase``) and the Create 2 driver implement it, so the procedure's
runner drives either without knowing which. Distances in metres, angles in radians,
counter-clockwise seen from above (REP 103).
"""

from __future__ import annotations

from typing import Protocol

from tropha_cli.geometry.transforms import Pose2D


class Base(Protocol):
    """A base that only turns in place and drives straight (paper section 4, Fig. 10).

    Each move returns when it is complete (or raises ``tropha_cli.errors.BaseError`` saying why
    it stopped: a bump, a cliff, a wheel drop, a mode drop, a silent stream, a vanished port).
    """

    def turn(self, angle_rad: float) -> None:
        """Turn in place by about ``angle_rad``."""
        ...

    def drive(self, distance_m: float) -> None:
        """Drive about ``distance_m`` along the current heading (negative = backwards)."""
        ...

    def stop(self) -> None:
        """Stop the wheels now (safe to call at any time, also after an error)."""
        ...

    def odometry(self) -> Pose2D:
        """The pose the base believes it is at, in its odometry frame (``odom``)."""
        ...
