"""The receiver's battery as a charger that reports its state of charge sees it: coulomb
counting, the charge the current brings divided by the capacity (no losses, no taper). Pure."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ReceiverBattery:
    """A battery of ``capacity_ah`` at ``share`` (0..1) of it."""

    capacity_ah: float
    share: float

    def charge(self, current_a: float, seconds: float) -> None:
        """``current_a`` for ``seconds`` into the battery (full stays full)."""
        self.share = min(1.0, self.share + current_a * seconds / 3600.0 / self.capacity_ah)
