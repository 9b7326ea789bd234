"""A simulated charger node on CAN: sends the DBC's status frames every period, obeys the command.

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

from tropha_cli.protocols.charger_config import ChargerConfig
from tropha_cli.protocols.charger_frames import ChargerFrames
from tropha_cli.sim.rig.battery import ReceiverBattery
from tropha_cli.sim.rig.coils import ChargerModel

log = logging.getLogger(__name__)

MAX_CATCH_UP_S = 0.2  # after a longer stall, late frames older than this are dropped, not sent
STATE_NAMES = {
    0: "off",
    1: "charging",
    2: "no_coupling",
}  # ChargerModel's states, as DBC value names


@dataclass(frozen=True)
class Frame:
    """A classic CAN data frame."""

    arbitration_id: int
    data: bytes
    is_extended_id: bool = False


class ChargerNode:
    """Pure core of the charger node, reading the DBC as the driver does (``ChargerFrames``).

    It obeys the command frame's enable signal with the profile's on/off values, stops charging
    when the command heartbeat stops for ``command_timeout_s`` (as real chargers do), and sends
    the current message (and the status message, if it is another one) every period.
    """

    def __init__(
        self,
        frames: ChargerFrames,
        config: ChargerConfig,
        model: ChargerModel,
        coupling: Callable[[], float],
        period_s: float,
        seed: int = 0,
        command_timeout_s: float | None = None,
        battery: ReceiverBattery | None = None,
    ) -> None:
        self.frames = frames
        self.battery = battery  # the receiver's, charged by the current sent; its share is sent
        self.config = config
        self.model = model
        self.coupling = coupling
        self.period_s = period_s
        self.command_timeout_s = command_timeout_s  # None: no timeout
        self.enabled = False
        self.silent = False  # fault injection: the node stops sending
        self.fault = False  # fault injection: the status reports a fault
        self.muted: set[str] = set()  # fault injection: messages (by name) no longer sent
        self.sent = 0
        self.dropped = 0  # frames skipped after a stall of the serving thread
        self.received = 0
        self.bad_frames = 0  # command frames that did not decode
        self.timeouts = 0  # times charging stopped because the heartbeat stopped
        self.commanded: dict[str, float] = {}  # the last command frame, decoded
        self._rng = random.Random(seed)
        self._command = frames.command
        self._status = frames.current
        self._messages = [frames.current]
        if frames.status is not None and frames.status is not frames.current:
            self._messages.append(frames.status)
        if config.battery is not None:
            battery_message = frames.db.get_message_by_name(config.battery.message)
            if battery_message not in self._messages:
                self._messages.append(battery_message)
        self._next_s: float | None = None
        self._now_s = 0.0
        self._last_command_s: float | None = None
        self._command_pending = False
        self._counter_max = 0
        if config.counter is not None:
            sig = self._status.get_signal_by_name(config.counter.signal)
            self._counter_max = (1 << sig.length) - 1

    def receive(self, frame: Frame) -> None:
        """Handle a frame from the bus (the command; others are ignored)."""
        if (frame.arbitration_id, frame.is_extended_id) != (
            self._command.frame_id,
            self._command.is_extended_frame,
        ):
            return
        try:
            values = self._command.decode(frame.data, decode_choices=False)
        except Exception:  # a frame that does not fit the DBC: a real charger ignores it
            self.bad_frames += 1
            return
        self.received += 1
        self.commanded = {k: float(v) for k, v in values.items()}
        self.enabled = abs(float(values[self.frames.enable_signal]) - self.frames.enable_on) < 1e-6
        self._command_pending = True

    def poll(self, now_s: float) -> list[Frame]:
        """Frames due by ``now_s`` (one set per period since the last poll)."""
        if self._command_pending:
            self._last_command_s = now_s
            self._command_pending = False
        if (
            self.enabled
            and self.command_timeout_s is not None
            and self._last_command_s is not None
            and now_s - self._last_command_s > self.command_timeout_s
        ):
            self.enabled = False  # the heartbeat stopped: a real charger stops charging
            self.timeouts += 1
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
                frames.extend(self._frames(k))
        return frames

    def next_due_s(self) -> float:
        """When the next status frame is due (monotonic seconds of the caller's clock)."""
        return self._next_s if self._next_s is not None else 0.0

    def _frames(self, k: float) -> list[Frame]:
        current, voltage, state = self.model.current_a(k, self.enabled, self._rng.gauss(0.0, 1.0))
        if self.battery is not None:
            self.battery.charge(current, self.period_s)
        c = self.config
        out = []
        for message in self._messages:
            if message.name in self.muted:
                continue
            values: dict[str, float] = {sig.name: 0 for sig in message.signals}
            if message is self._status:
                values[c.current.signal] = round(current, 3)
                if c.counter is not None:
                    values[c.counter.signal] = self.sent & self._counter_max
            if c.voltage is not None and c.voltage.message == message.name:
                values[c.voltage.signal] = voltage
            if c.battery is not None and c.battery.message == message.name:
                share = self.battery.share if self.battery is not None else 0.0
                values[c.battery.signal] = self.frames.battery_value(share)
            if c.status is not None and c.status.message == message.name:
                values[c.status.signal] = self._status_value(message, state)
            data = message.encode(values, scaling=True, strict=False)
            out.append(Frame(message.frame_id, bytes(data), message.is_extended_frame))
        self.sent += 1
        return out

    def _status_value(self, message: Any, state: int) -> float:
        """The status signal's value: the model's state by its DBC name, a fault when injected."""
        assert self.config.status is not None
        sig = message.get_signal_by_name(self.config.status.signal)
        if self.fault:
            if self.frames.fault_values:
                return min(self.frames.fault_values)
            mask = self.frames.fault_mask or 1
            return float((mask & -mask) * sig.scale + sig.offset)  # its lowest fault bit
        by_name = {str(name): raw for raw, name in (sig.choices or {}).items()}
        name = STATE_NAMES[state]
        if name in by_name:  # a DBC that names the states (tropha's own) gets them
            return float(by_name[name] * sig.scale + sig.offset)
        return 0.0  # otherwise the healthy value: no error bits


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
