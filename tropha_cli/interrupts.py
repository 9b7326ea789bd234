"""Holding Ctrl-C back while something must not be cut in half (a log being closed).

Ctrl-C raises KeyboardInterrupt wherever the main thread is; in the middle of writing an MCAP
summary that leaves a log no reader can open. ``deferred_interrupt`` lets the block finish and
then delivers the interrupt the usual way, so the run still stops at once.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


@contextmanager
def deferred_interrupt() -> Iterator[None]:
    """Run the block with SIGINT held; one that came meanwhile is handled when it ends."""
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread handles signals, and it may not set handlers elsewhere
        return
    previous = signal.getsignal(signal.SIGINT)
    if not callable(previous):  # ignored (a background job) or not Python's: nothing to hold
        yield
        return
    held: list[Any] = []
    signal.signal(signal.SIGINT, lambda signum, frame: held.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if held:
            previous(signal.SIGINT, held[0])
