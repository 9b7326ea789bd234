"""Whether a replayed decision is the logged one: what it decides equal, its numbers within a tolerance.

A decision has discrete fields (the command's kind, phase and target, whether the charger is
switched on, the result code, the estimate's robot and whether it was accepted) and continuous
ones (the move's turns in degrees and drive in mm, the estimate's viewpoint and degree of belief).
The discrete ones must be equal: a different kind, phase, robot or code is another branch of the
procedure. The continuous ones may differ by float noise: the same log replayed with another
numpy or OpenCV build gives the same moves to the 13th digit, not to the last bit (seen: a turn of
-83.81138286825424 deg logged, -83.81138286825431 replayed with numpy 2.4 / OpenCV 5.1).

Why 1e-6 mm and 1e-6 deg: a thousandth of a micrometre and a millionth of a degree are a thousand
times below anything a base can execute (a Create 2 encoder tick is 0.44 mm of wheel travel) and
millions of times above float64 noise on the distances involved (1e-6 mm of 750 mm is 1.3e-9
relative, where that noise is 1e-16). Numbers with no unit (the degree of belief, a ratio of
posteriors that spans 1 to 1e6) are compared relative to their size, to 1e-6. Pure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

TEXT_KEYS = ("reason",)  # what a command says for people, not what it decides


@dataclass(frozen=True)
class Tolerance:
    """How far a replayed number may be from the logged one, by the unit its name ends in."""

    mm: float = 1e-6
    deg: float = 1e-6
    s: float = 1e-9
    relative: float = 1e-6  # numbers without a unit: |a - b| <= relative * max(|a|, |b|)

    @classmethod
    def exact(cls) -> Tolerance:
        """Bit for bit: every number equal (``tropha dock --replay --exact``)."""
        return cls(0.0, 0.0, 0.0, 0.0)

    @property
    def is_exact(self) -> bool:
        return self == Tolerance.exact()

    def allowed(self, key: str, logged: float, replayed: float) -> float:
        """The largest difference allowed between two values of the field ``key``."""
        for suffix, limit in (("_mm", self.mm), ("_deg", self.deg), ("_s", self.s)):
            if key.endswith(suffix):
                return limit
        return self.relative * max(abs(logged), abs(replayed))

    def to_json(self) -> dict[str, Any]:
        return {
            "mode": "exact" if self.is_exact else "tolerance",
            "mm": self.mm,
            "deg": self.deg,
            "s": self.s,
            "relative": self.relative,
        }

    def describe(self) -> str:
        if self.is_exact:
            return "bit for bit"
        return f"within {self.mm:g} mm, {self.deg:g} deg, relative {self.relative:g}"


REPLAY_TOLERANCE = Tolerance()  # what ``tropha dock --replay`` allows unless told --exact


@dataclass(frozen=True)
class Comparison:
    """One decision compared: the fields that disagree, and each number's difference."""

    disagree: tuple[str, ...]
    differences: dict[str, float]  # numeric field -> |logged - replayed| (0 where equal)

    @property
    def agrees(self) -> bool:
        return not self.disagree


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def compare(
    logged: Mapping[str, Any], replayed: Mapping[str, Any], tolerance: Tolerance
) -> Comparison:
    """Compare two decisions field by field; text fields (the reason) are left out."""
    disagree: list[str] = []
    differences: dict[str, float] = {}
    for key in sorted((set(logged) | set(replayed)) - set(TEXT_KEYS)):
        a, b = logged.get(key), replayed.get(key)
        if _is_number(a) and _is_number(b):
            x, y = float(a), float(b)  # type: ignore[arg-type]
            if math.isnan(x) and math.isnan(y):
                differences[key] = 0.0
                continue
            difference = abs(x - y)
            differences[key] = difference
            if not difference <= tolerance.allowed(key, x, y):  # NaN against a number: not <=
                disagree.append(key)
        elif a != b:
            disagree.append(key)
    return Comparison(tuple(disagree), differences)
