"""Device URLs, and ``sim://``: where a profile says a simulator serves the device.

A profile names each device by where it is: a serial port or pyserial URL (``[stage] port``,
``[base] port``), a CAN channel (``[charger] channel``), a camera source. ``sim://`` there means
"serve the built-in simulator of this device here": a program that speaks the device's real
protocol (Grbl lines, the Create 2 Open Interface, CAN frames, over a pty or a virtual bus),
which the real driver then opens as it would the device.

Which simulator serves which kind of device is looked up here, the way pyserial finds the
handler of a URL scheme (``serial.protocol_handler_packages``) and python-can the class of an
interface name: the modules in ``HANDLER_MODULES`` are imported on first use, each holding a
``SIMULATORS`` table (kind -> factory), and ``register`` adds one at run time. Drivers and runs
ask here; none of them imports a simulator, and no simulator imports a driver.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from typing import Any

from tropha_cli.errors import InputError

SIM_URL = "sim://"
# Imported on the first sim:// a run opens (tropha's own simulators; see sim/handlers.py)
HANDLER_MODULES = ["tropha_cli.sim.handlers"]

Factory = Callable[..., AbstractContextManager[Any]]
_registered: dict[str, Factory] = {}


def is_simulated(where: object) -> bool:
    """Whether a port, channel or camera source asks for the simulator (``sim://``)."""
    return where == SIM_URL


def register(kind: str, factory: Factory) -> None:
    """Serve ``sim://`` for ``kind`` devices with ``factory`` (before the built-in ones)."""
    _registered[kind] = factory


def simulator(kind: str) -> Factory:
    """The factory of the simulator that serves ``sim://`` for a ``kind`` device.

    Kinds: ``create2`` (a base: yields the pty path of its Open Interface), ``rig`` (a coil rig's
    stage and charger), ``transmitter`` (a docking transmitter's base, camera and charger).
    """
    if kind in _registered:
        return _registered[kind]
    for name in HANDLER_MODULES:
        table = getattr(importlib.import_module(name), "SIMULATORS", {})
        if kind in table:
            return table[kind]  # type: ignore[no-any-return]
    raise InputError(
        f"no simulator serves {SIM_URL} for a {kind}",
        hint=f"name the real device instead of {SIM_URL} in the profile",
    )


@contextmanager
def served(kind: str, url: str, *args: Any) -> Iterator[str]:
    """``url`` itself, or for ``sim://`` the endpoint of the ``kind`` simulator started for it.

    The simulator is made from ``args`` (the device's configuration) and stopped on the way out.
    """
    if not is_simulated(url):
        yield url
        return
    with simulator(kind)(*args) as endpoint:
        yield endpoint
