"""A simulated charger node on CAN: sends the DBC's status frame every period, obeys enable.

``ChargerNode`` is the pure core (frames in, frames out, time passed in); ``VirtualBusNode``
serves it in-process on python-can's virtual bus; ``tropha_cli.sim.rig.slcan`` serves it behind an
SLCAN (Lawicel) adapter on a pty. The current comes from a coupling callback (the coil physics at
the stage's pose) through a :class:`~tropha_cli.sim.rig.coils.ChargerModel`.
"""

from __future__ import annotations

import logging
import random
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from tropha_cli.rig.profile import ChargerConfig
from tropha_cli.sim.rig.coils import ChargerModel

log = logging.getLogger(__name__)

MAX_CATCH_UP_S = 0.2  # after a longer stall, late frames older than this are dropped, not sent


@dataclass(frozen=True)
class Frame:
    """A classic CAN data frame."""

    arbitration_id: int
    data: bytes
    is_extended_id: bool = False


class ChargerNode:
    """Pure core of the charger node; ``db`` is a cantools database, names from the profile."""

    def __init__(
        self,
        db: Any,
        config: ChargerConfig,
        model: ChargerModel,
        coupling: Callable[[], float],
        period_s: float,
        seed: int = 0,
    ) -> None:
        self.config = config
        self.model = model
        self.coupling = coupling
        self.period_s = period_s
        self.enabled = False
        self.silent = False  # fault injection: the node stops sending
        self.sent = 0
        self.dropped = 0  # frames skipped after a stall of the serving thread
        self.received = 0
        self._rng = random.Random(seed)
        self._command = db.get_message_by_name(config.enable.message)
        self._status = db.get_message_by_name(config.current.message)
        self._next_s: float | None = None
        self._counter_max = 0
        if config.counter is not None:
            sig = self._status.get_signal_by_name(config.counter.signal)
            self._counter_max = (1 << sig.length) - 1

    def receive(self, frame: Frame) -> None:
        """Handle a frame from the bus (the enable command; others are ignored)."""
        if frame.arbitration_id != self._command.frame_id:
            return
        self.received += 1
        values = self._command.decode(frame.data, decode_choices=False)
        self.enabled = float(values[self.config.enable.signal]) >= 0.5

    def poll(self, now_s: float) -> list[Frame]:
        """Status frames due by ``now_s`` (one per period since the last poll)."""
        if self._next_s is None:
            self._next_s = now_s
        frames: list[Frame] = []
        if now_s - self._next_s > MAX_CATCH_UP_S:
            self.dropped += int((now_s - self._next_s - MAX_CATCH_UP_S) / self.period_s)
            self._next_s = now_s - MAX_CATCH_UP_S
        if self._next_s > now_s:
            return frames
        # One look at the physics per burst: a burst must not mix poses from before and after
        # the stage arrived, since all of it reaches the bus after the last frame is built.
        k = self.coupling() if self.enabled else 0.0
        while self._next_s <= now_s:
            self._next_s += self.period_s
            if not self.silent:
                frames.append(self._status_frame(k))
        return frames

    def next_due_s(self) -> float:
        """When the next status frame is due (monotonic seconds of the caller's clock)."""
        return self._next_s if self._next_s is not None else 0.0

    def _status_frame(self, k: float) -> Frame:
        current, voltage, state = self.model.current_a(k, self.enabled, self._rng.gauss(0.0, 1.0))
        c = self.config
        values: dict[str, float] = {sig.name: 0 for sig in self._status.signals}
        values[c.current.signal] = round(current, 3)
        if c.voltage is not None and c.voltage.message == self._status.name:
            values[c.voltage.signal] = voltage
        if c.status is not None and c.status.message == self._status.name:
            values[c.status.signal] = state
        if c.counter is not None:
            values[c.counter.signal] = self.sent & self._counter_max
        self.sent += 1
        data = self._status.encode(values, scaling=True, strict=False)
        return Frame(self._status.frame_id, bytes(data), self._status.is_extended_frame)


class VirtualBusNode:
    """Serve a :class:`ChargerNode` on python-can's in-process virtual bus, in a thread."""

    def __init__(self, node: ChargerNode, channel: str) -> None:
        import can

        self.node = node
        self.channel = channel
        # Frames keep the time their values were taken (not the later send time), like a node
        # that stamps its measurements.
        self._bus = can.Bus(
            interface="virtual",
            channel=channel,
            receive_own_messages=False,
            preserve_timestamps=True,
        )
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="charger-node", daemon=True)
        self.error: BaseException | None = None

    def __enter__(self) -> VirtualBusNode:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def running(self) -> bool:
        """Whether the serving thread is alive."""
        return self._thread.is_alive()

    def close(self) -> None:
        """Stop the thread and shut the bus down."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._bus.shutdown()

    def _serve(self) -> None:
        import can

        try:
            while not self._stop.is_set():
                now = time.monotonic()
                stamp = time.time()
                for frame in self.node.poll(now):
                    self._bus.send(
                        can.Message(
                            timestamp=stamp,
                            arbitration_id=frame.arbitration_id,
                            data=frame.data,
                            is_extended_id=frame.is_extended_id,
                        )
                    )
                wait = max(self.node.next_due_s() - time.monotonic(), 0.0)
                msg = self._bus.recv(timeout=min(wait, 0.05))
                while msg is not None:
                    self.node.receive(
                        Frame(msg.arbitration_id, bytes(msg.data), msg.is_extended_id)
                    )
                    msg = self._bus.recv(timeout=0.0)
        except Exception as err:  # surfaced through .error; the driver then sees silence
            self.error = err
            log.exception("charger node stopped")
