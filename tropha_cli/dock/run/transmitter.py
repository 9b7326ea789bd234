"""Open the transmitter's devices from its profile: base, camera, charger and a clock.

Every part is the real driver over its real transport; a part whose profile field says
``sim://`` talks to a simulator served on a pty (``tropha_cli.sim.world.hil``), except the
camera, which is then the simulated world's renderer behind the same ``CameraSource``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from typing import Any

from tropha_cli.dock.run.profile import TransmitterProfile
from tropha_cli.dock.run.runner import Robot
from tropha_cli.hw.urls import is_simulated, simulator


class WallClock:
    """The host's time: wall-clock nanoseconds (log times), real sleeps."""

    def now_ns(self) -> int:
        return time.time_ns()

    def sleep(self, seconds: float) -> None:
        time.sleep(seconds)


class CanChargerSwitch:
    """The CAN charger as the procedure needs it: on, off, the latest fresh reading."""

    def __init__(self, charger: Any) -> None:
        self.charger = charger

    def enable(self) -> None:
        self.charger.enable()

    def disable(self) -> None:
        self.charger.disable()

    def charger_reading(self) -> tuple[float, float | None]:
        reading = self.charger.read()  # ChargerError when stale: a hardware fault
        # battery_share None: the profile maps no battery signal
        return float(reading.current_a), reading.battery_share


@contextmanager
def open_transmitter(profile: TransmitterProfile) -> Iterator[tuple[Robot, Any]]:
    """The profile's devices, opened (simulators first); yields (devices, the HIL world or None).

    On the way out, in reverse order: the charger disabled and its bus shut, the camera
    released, the base stopped and put in Passive, the simulators stopped.
    """
    from tropha_cli.hw.charger import open_charger
    from tropha_cli.hw.charger_plan import check_charger
    from tropha_cli.hw.create2 import open_base

    check_charger(profile.charger)  # before the base or a simulator starts
    with ExitStack() as stack:
        hil = None
        if profile.simulated_parts:
            hil = stack.enter_context(simulator("transmitter")(profile))
        base_port = hil.base_port if hil is not None and hil.base_port else None
        base = stack.enter_context(open_base(profile.base, port=base_port))
        if is_simulated(profile.camera.source):
            assert hil is not None
            camera: Any = hil.world
        else:
            from tropha_cli.hw.camera import Cv2Camera

            camera = stack.enter_context(Cv2Camera(profile.camera.source, profile.camera.timeout_s))
        channel = hil.can_channel if hil is not None and hil.can_channel else None
        options = hil.can_options if hil is not None and hil.can_channel else None
        charger = stack.enter_context(open_charger(profile.charger, channel, options))
        yield Robot(base, camera, CanChargerSwitch(charger), WallClock()), hil
