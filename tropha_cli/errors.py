"""The error tree of tropha and the exit code of each branch.

Every error a user can cause or fix derives from :class:`TrophaError`; the CLI prints
``Error: <message>`` (and the hint, if any) and exits with ``exit_code``. Anything else is a
bug and shows a traceback. Library errors are wrapped at the boundary with ``raise ... from err``.
"""

from __future__ import annotations


class TrophaError(Exception):
    """Base of all errors a user can act on."""

    exit_code = 1

    def __init__(self, message: str, hint: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.hint = hint

    def __str__(self) -> str:
        return self.message


class InputError(TrophaError):
    """A bad argument, option or value given on the command line."""

    exit_code = 2


class DataError(TrophaError):
    """A file that is missing, malformed, of another version or inconsistent with the others."""

    exit_code = 3


class DeviceError(TrophaError):
    """A device (serial port, CAN bus, camera, robot base) failed, vanished or answered wrongly."""

    exit_code = 4


class StageError(DeviceError):
    """The positioning stage (GRBL) reported an error or alarm, or stopped answering."""


class ChargerError(DeviceError):
    """The charger on the CAN bus is silent, stale or refused a command."""


class BaseError(DeviceError):
    """The robot base stopped a move (bump, cliff, wheel drop, mode drop, silence) or vanished."""


class CameraError(DeviceError):
    """The camera gave no frame in time, or disconnected."""


class ProcedureError(TrophaError):
    """A procedure ran to its end without success (docking failed, no estimate accepted)."""

    exit_code = 5


class Interrupted(TrophaError):
    """The user interrupted a run (Ctrl-C); whatever was measured has been kept."""

    exit_code = 130
