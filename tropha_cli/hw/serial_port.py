"""Open serial ports through ``serial.serial_for_url``: a device path, a pty, or a pyserial URL."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, Protocol

from tropha_cli.errors import DeviceError

READ_TIMEOUT_S = 0.005  # short reads: drivers keep their own deadlines


class SerialLike(Protocol):
    """What the drivers need of a pyserial port (``serial_for_url`` gives one)."""

    timeout: float | None

    def write(self, data: bytes) -> int | None: ...
    def read(self, size: int = 1) -> bytes: ...
    @property
    def in_waiting(self) -> int: ...
    def reset_input_buffer(self) -> None: ...


@contextmanager
def open_serial(url: str, baud: int, what: str = "serial port") -> Iterator[Any]:
    """Open ``url`` (``/dev/ttyACM0``, ``spy:///dev/ttyACM0``, ``loop://`` ...) and close it after."""
    import serial  # pyserial; imported here so that the CLI starts fast

    try:
        port = serial.serial_for_url(url, baudrate=baud, timeout=READ_TIMEOUT_S, write_timeout=2.0)
    except (serial.SerialException, ValueError, OSError) as err:
        raise DeviceError(
            f"cannot open {what} {url}: {err}",
            hint="check [stage] port in the rig profile or pass --stage-port "
            "(list ports with 'python -m serial.tools.list_ports')",
        ) from err
    try:
        yield port
    finally:
        try:
            port.close()
        except (serial.SerialException, OSError):
            pass  # the port vanished; nothing left to close
