"""An SLCAN (Lawicel CAN232/CANUSB ASCII protocol) adapter core with a charger node behind it.

Pure: ``feed(bytes) -> bytes`` for what the host writes, ``advance(dt_s) -> bytes`` for frames
from the bus; served on a pty by :class:`tropha_cli.sim.pty.PtyServer`, so python-can's ``slcan``
interface talks to it through the real serial path. Commands end with CR; the adapter answers
CR for success and BEL (0x07) for an error; ``t``/``T`` transmits are acknowledged ``z``/``Z``.
"""

from __future__ import annotations

import re

from tropha_cli.sim.rig.charger_node import ChargerNode, Frame

OK, ERROR = b"\r", b"\x07"
# Lawicel "Sn" bit rates. S7 is 800 kbit/s in the Lawicel spec; python-can's slcan driver sends
# S7 when asked for 750000, so the bus really runs at 800k (see tropha_cli.hw.charger).
LAWICEL_BITRATES = {0: 10_000, 1: 20_000, 2: 50_000, 3: 100_000, 4: 125_000, 5: 250_000,
                    6: 500_000, 7: 800_000, 8: 1_000_000}  # fmt: skip
VERSION_REPLY = b"V1013\r"  # hardware 1.0, software 1.3
SERIAL_REPLY = b"NTRPH\r"


class SlcanAdapter:
    """The adapter: ASCII commands from the host, frames to and from the node."""

    def __init__(self, node: ChargerNode) -> None:
        self.node = node
        self.bitrate: int | None = None
        self.is_open = False
        self.listen_only = False
        self.timestamps = False
        self.now_s = 0.0
        self.errors = 0  # commands answered with BEL
        self._line = bytearray()

    def feed(self, data: bytes) -> bytes:
        """Take host bytes; answer every complete command."""
        out = bytearray()
        for byte in data:
            if byte == 0x0D:
                out += self._command(bytes(self._line).decode("ascii", "replace"))
                self._line.clear()
            elif byte != 0x0A:
                self._line.append(byte)
        return bytes(out)

    def advance(self, dt_s: float) -> bytes:
        """Let time pass; frames the node sent meanwhile, if the channel is open."""
        self.now_s += dt_s
        frames = self.node.poll(self.now_s)
        if not self.is_open:
            return b""
        return b"".join(encode_frame(f, self._stamp()) for f in frames)

    def _stamp(self) -> int | None:
        # Lawicel time stamps: milliseconds, wrapping at 60 000
        return int(self.now_s * 1000) % 60000 if self.timestamps else None

    def _command(self, cmd: str) -> bytes:
        if not cmd:
            return self._fail()
        head, rest = cmd[0], cmd[1:]
        if head == "S" and rest.isdigit() and int(rest) in LAWICEL_BITRATES:
            if self.is_open:
                return self._fail()
            self.bitrate = LAWICEL_BITRATES[int(rest)]
            return OK
        if head == "s" and len(rest) == 4:
            if self.is_open:
                return self._fail()
            self.bitrate = None  # custom BTR0/BTR1; not modelled
            return OK
        if head in ("O", "L"):
            if self.is_open:
                return self._fail()
            self.is_open, self.listen_only = True, head == "L"
            return OK
        if head == "C":
            if not self.is_open:
                return self._fail()
            self.is_open = False
            return OK
        if head in ("t", "T", "r", "R"):
            if not self.is_open or self.listen_only:
                return self._fail()
            frame = decode_frame(cmd)
            if frame is None:
                return self._fail()
            if head in ("t", "T"):
                self.node.receive(frame)
            return b"z\r" if head in ("t", "r") else b"Z\r"
        if head == "V":
            return VERSION_REPLY
        if head == "N":
            return SERIAL_REPLY
        if head == "F":
            return b"F00\r" if self.is_open else self._fail()
        if head == "Z" and rest in ("0", "1"):
            self.timestamps = rest == "1"
            return OK
        return self._fail()

    def _fail(self) -> bytes:
        self.errors += 1
        return ERROR


def encode_frame(frame: Frame, stamp_ms: int | None = None) -> bytes:
    """``tIIILDD..`` (standard) or ``TIIIIIIIILDD..`` (extended), CR-terminated."""
    data = frame.data.hex().upper()
    if frame.is_extended_id:
        text = f"T{frame.arbitration_id:08X}{len(frame.data)}{data}"
    else:
        text = f"t{frame.arbitration_id:03X}{len(frame.data)}{data}"
    if stamp_ms is not None:
        text += f"{stamp_ms:04X}"
    return (text + "\r").encode("ascii")


_HEX = re.compile(r"[0-9A-Fa-f]*")


def decode_frame(cmd: str) -> Frame | None:
    """Parse a transmit command (``t``/``T``/``r``/``R``); None if malformed.

    Strict, as an adapter's firmware is: hex digits only (Python's ``int`` would take ``_``,
    ``+`` and spaces), an identifier within 11 or 29 bits, a length of 0..8 that the data fills.
    """
    if not cmd or cmd[0] not in "tTrR" or not _HEX.fullmatch(cmd[1:]):
        return None
    extended = cmd[0] in "TR"
    id_len = 8 if extended else 3
    if len(cmd) < 2 + id_len:
        return None
    arb = int(cmd[1 : 1 + id_len], 16)
    dlc = int(cmd[1 + id_len], 16)
    if dlc > 8 or arb >= 1 << (29 if extended else 11):
        return None
    payload = cmd[2 + id_len :]
    if cmd[0] in "rR":
        return Frame(arb, b"", extended) if not payload else None
    if len(payload) != 2 * dlc:
        return None
    return Frame(arb, bytes.fromhex(payload), extended)
