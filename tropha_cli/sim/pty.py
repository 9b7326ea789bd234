"""Serve a byte-protocol simulator on a pseudo-terminal, so drivers use the real serial path.

A thin adapter: a thread reads what the driver writes to the pty, feeds it to the protocol core
and writes the answers back; between reads it advances the core's clock. The slave side is put
in raw mode at once, before any client opens it, so the line discipline neither echoes our own
output back nor turns CR into LF.
"""

from __future__ import annotations

import errno
import os
import select
import threading
import time
import tty
from typing import Protocol

POLL_S = 0.001  # how often the core's clock advances while the host is silent


class ByteDevice(Protocol):
    """A protocol core that the pty adapter can serve."""

    def feed(self, data: bytes) -> bytes:
        """Take bytes from the host; return the answer."""
        ...

    def advance(self, dt_s: float) -> bytes:
        """Let ``dt_s`` seconds of device time pass; return what the device sent meanwhile."""
        ...


class PtyServer:
    """Run ``device`` behind a pty; ``path`` is the port name a serial driver opens.

    settle_s: device time that still passes when the server closes (see :meth:`close`).
    """

    def __init__(
        self,
        device: ByteDevice,
        name: str = "sim",
        time_scale: float = 1.0,
        settle_s: float = 0.0,
    ) -> None:
        self.device = device
        self.name = name
        self.time_scale = time_scale
        self.settle_s = settle_s
        self.lock = threading.Lock()  # held while the core runs; take it to touch the core
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def __enter__(self) -> PtyServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def running(self) -> bool:
        """Whether the serving thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        """Start serving in a daemon thread."""
        self._thread = threading.Thread(target=self._serve, name=f"pty-{self.name}", daemon=True)
        self._thread.start()

    def vanish(self) -> None:
        """Simulate an unplugged device: stop serving and close both ends of the pty."""
        self._stop_serving()
        self._release()

    def close(self) -> None:
        """Stop serving and release the pty.

        What the host wrote before the close still reaches the device (a real cable delivers
        bytes already sent), and the device then runs ``settle_s`` more seconds of its own time:
        a robot told to stop keeps ramping its wheels down after nobody listens any more. Without
        this a loaded machine could freeze the simulator between a stop command and its effect.
        """
        self._stop_serving()
        if self._master >= 0:
            pending = _read_pending(self._master)
            with self.lock:
                if pending:
                    self.device.feed(pending)
                if self.settle_s > 0.0:
                    self.device.advance(self.settle_s)
        self._release()

    def _stop_serving(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)

    def _release(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = -1

    def _serve(self) -> None:
        last = time.monotonic()
        try:
            while not self._stop.is_set():
                ready, _, _ = select.select([self._master], [], [], POLL_S)
                data = b""
                if ready:
                    try:
                        data = os.read(self._master, 4096)
                    except OSError as err:
                        if err.errno == errno.EIO:  # no client has the slave open right now
                            time.sleep(POLL_S)
                            continue
                        raise
                now = time.monotonic()
                with self.lock:
                    out = self.device.advance((now - last) * self.time_scale)
                    if data:
                        out += self.device.feed(data)
                last = now
                if out:
                    _write_all(self._master, out)
        except OSError as err:
            if not self._stop.is_set():
                self.error = err


def _read_pending(fd: int) -> bytes:
    """Whatever can be read from ``fd`` right now, without waiting."""
    chunks = []
    while select.select([fd], [], [], 0)[0]:
        try:
            chunk = os.read(fd, 4096)
        except OSError:
            break
        if not chunk:
            break
        chunks.append(chunk)
    return b"".join(chunks)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        written = os.write(fd, view)
        view = view[written:]
