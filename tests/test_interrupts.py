"""Ctrl-C held back while a log is closed, then delivered."""

from __future__ import annotations

import os
import signal

import pytest

from tropha_cli.interrupts import deferred_interrupt


def test_an_interrupt_in_the_block_comes_when_it_ends() -> None:
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    finished = []
    try:
        with pytest.raises(KeyboardInterrupt), deferred_interrupt():
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # Python runs handlers between bytecodes: give it room
                pass
            finished.append(True)
        assert finished == [True]  # the block ran to its end first
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, previous)


def test_without_an_interrupt_nothing_is_raised() -> None:
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with deferred_interrupt():
            pass
    finally:
        signal.signal(signal.SIGINT, previous)
