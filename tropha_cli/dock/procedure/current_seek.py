"""Current-seeking final alignment: after the marker's alignment, small moves that look for the
charging current's maximum (issue: dock where the current is). Pure: a reading in, a decision
out, like the rest of the procedure.

The marker says where the dock is as far as the camera's mount is known; the current says how
well the coils really face each other. When the current after the alignment is below the
target, the search probes the robot's degrees of freedom at the coil, closer (the coils' gap:
a camera mount that is off along the robot makes it stop short), sideways (lateral) and turning
(yaw), one at a time, in both directions: a probe that raises the current by more
than the reading's noise (``gain_a``) is kept and the search goes on that way; one that does not
is undone and the other direction, then the other axis, is tried; after a round without gain
the steps are halved. It stops at the target, when the steps are below their minimum (the
current is flat there), or when its budget of moves or seconds is spent, and then goes back to
the best reading. It never leaves the region around the aligned pose the coils tolerate
(``range_mm``, ``range_deg``: the rig's measured tolerance when the run has one; ``range_gap_mm``
closer or farther).

Where the first step goes is the coupling map's: the current falls with the offset as a
Gaussian whose 90 % width is the rig's tolerance (``falloff_mm``, ``falloff_deg``,
``falloff_gap_mm``), so a reading at a share r of the peak puts the coils about
falloff * sqrt(ln r / ln 0.9) from it; the first step on each axis is half that (within its
range): the offset is shared between the axes, and a step closer must not push the coils into
each other. A sideways move of a differential-drive base is two zig-zag
moves (turn, back, turn; turn, forward, turn), which leave its heading and its distance to the
dock as they were.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from tropha_cli.geometry.motion import MovePlan

APPROACH, LATERAL, YAW = 0, 1, 2
AXIS_NAMES = ("closer", "lateral", "yaw")
UNITS = ("mm", "mm", "deg")
ZIGZAG_RAD = math.radians(20.0)  # the angle of a sideways move's zig-zag


@dataclass(frozen=True)
class SeekConfig:
    """The search's bounds and its model of the coils (see the module docstring)."""

    moves: int = 14  # micro-moves at most (a sideways probe is two); 0: no search
    # The search goes on until the current is this share of the coupling map's peak (the
    # charge counts from 90 %: a success then charges at least here, or where it was flat)
    target_share: float = 0.95
    time_s: float = 40.0
    gain_a: float = 0.004  # a gain below this is the reading's noise (the charger's 2 mA)
    falloff_mm: float = 8.0  # the offsets at which the current falls to 90 % of its peak
    falloff_deg: float = 10.0
    falloff_gap_mm: float = 4.0
    min_step_mm: float = 1.0
    min_step_deg: float = 0.5
    # The region around the aligned pose the search stays in: where the rig measured any
    # current at all (about 2.5 falloffs sideways)
    range_mm: float = 25.0
    range_deg: float = 10.0
    range_gap_mm: float = 10.0


@dataclass(frozen=True)
class Seek:
    """Where a search stands: the best reading and where it was, where the robot is now (both
    from the aligned pose: closer m, sideways m, turned rad), what it probes next, what it has
    spent."""

    started_ns: int
    peak_a: float  # the current the coupling map's peak is (the target / 0.9)
    best_a: float
    best: tuple[float, float, float]
    at: tuple[float, float, float]
    axis: int = APPROACH
    direction: int = 1
    scale: float = 1.0  # the steps' share of their first size (halved after a round)
    moves: int = 0
    tried: int = 0  # probes since the best improved (6: a whole round, every axis both ways)
    first: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the first step of each axis (m, rad)
    ended: str = ""  # why the search ended ('' while it goes on)
    gained: tuple[int, int] = (-1, 0)  # the axis and direction of the last gain
    flipped: bool = False  # this axis's other direction was tried


@dataclass(frozen=True)
class SeekStep:
    """What the search does after a reading: moves (and why), or stop (why, and whether the
    best reading reached the target)."""

    seek: Seek
    plans: tuple[MovePlan, ...] = ()
    reason: str = ""

    @property
    def stopped(self) -> str:
        """Why the search ended ('' while it goes on)."""
        return self.seek.ended


def start(current_a: float, t_ns: int, target_a: float, cfg: SeekConfig) -> Seek:
    """A search from the aligned pose to ``target_a`` (``target_share`` of the coupling map's
    peak), its first steps sized by the map."""
    peak = target_a / cfg.target_share
    share = min(max(current_a / peak, 1e-3), 0.99)
    reach = math.sqrt(math.log(share) / math.log(0.9)) / 2  # half the falloffs from the peak
    closer = min(max(cfg.falloff_gap_mm * reach, cfg.min_step_mm), cfg.range_gap_mm) / 1000
    lateral = min(max(cfg.falloff_mm * reach, cfg.min_step_mm), cfg.range_mm) / 1000
    yaw = math.radians(min(max(cfg.falloff_deg * reach, cfg.min_step_deg), cfg.range_deg))
    origin = (0.0, 0.0, 0.0)
    # No current at all: the coils may be pushed together as well as far apart; the safe way
    # is back first.
    direction = -1 if current_a <= cfg.gain_a else 1
    return Seek(
        t_ns, peak, current_a, origin, origin, direction=direction, first=(closer, lateral, yaw)
    )


def step(seek: Seek, current_a: float, t_ns: int, target_a: float, cfg: SeekConfig) -> SeekStep:
    """The search's next move after reading ``current_a`` at ``seek.at``."""
    if current_a > seek.best_a + cfg.gain_a:
        gained = (seek.axis, seek.direction) if seek.at != seek.best else seek.gained
        seek = replace(seek, best_a=current_a, best=seek.at, tried=0, gained=gained)
    elif seek.at != seek.best:
        seek = _next_probe(seek)  # that probe gained nothing: the next one starts from the best
    if seek.best_a >= target_a:
        return _stop(seek, f"{seek.best_a:.3f} A >= {target_a:g} A", cfg)
    if (t_ns - seek.started_ns) / 1e9 >= cfg.time_s:
        return _stop(seek, f"no time left ({cfg.time_s:g} s)", cfg)
    floors = (cfg.min_step_mm / 1000, cfg.min_step_mm / 1000, math.radians(cfg.min_step_deg))
    bounds = (cfg.range_gap_mm / 1000, cfg.range_mm / 1000, math.radians(cfg.range_deg))
    for _ in range(12):  # at most two rounds of probes, each within the range, to find the next
        if seek.tried >= 2 * len(AXIS_NAMES):
            seek = replace(seek, scale=seek.scale / 2, tried=0)
        size = seek.first[seek.axis] * seek.scale
        if all(first * seek.scale < floor for first, floor in zip(seek.first, floors, strict=True)):
            return _stop(seek, "the current is flat here (the steps are at their minimum)", cfg)
        target = list(seek.best)
        target[seek.axis] += seek.direction * size
        if size >= floors[seek.axis] and abs(target[seek.axis]) <= bounds[seek.axis] + 1e-12:
            to = (target[0], target[1], target[2])
            plans = moves_between(seek.at, to)
            if seek.moves + len(plans) + len(moves_between(to, seek.best)) > cfg.moves:
                return _stop(seek, f"no moves left ({cfg.moves})", cfg)
            unit = math.degrees(size) if seek.axis == YAW else size * 1000
            sign = "+" if seek.direction > 0 else "-"
            reason = (
                f"current {current_a:.3f} A < {target_a:g} A: probe {AXIS_NAMES[seek.axis]} "
                f"{sign}{unit:.1f} {UNITS[seek.axis]} (best {seek.best_a:.3f} A)"
            )
            moved = replace(seek, at=to, moves=seek.moves + len(plans))
            return SeekStep(moved, plans, reason)
        seek = _next_probe(seek)  # too small, or out of the region: the next direction or axis
    return _stop(seek, "no probe left inside the tolerated region", cfg)


def _next_probe(seek: Seek) -> Seek:
    """After a probe that gained nothing: the other direction (unless the best was reached
    coming that way: the other side is where the search came from), then the next axis."""
    if not seek.flipped and seek.gained != (seek.axis, seek.direction):
        return replace(seek, direction=-seek.direction, flipped=True, tried=seek.tried + 1)
    return replace(
        seek, axis=(seek.axis + 1) % len(AXIS_NAMES), direction=1, flipped=False,
        tried=seek.tried + 1,
    )  # fmt: skip


def _stop(seek: Seek, why: str, cfg: SeekConfig) -> SeekStep:
    """End the search at its best reading (moving back there if the robot is elsewhere)."""
    plans = moves_between(seek.at, seek.best)
    back = replace(seek, at=seek.best, moves=seek.moves + len(plans), ended=why)
    reason = f"current-seeking ends: {why}; back to the best ({seek.best_a:.3f} A)" if plans else ""
    return SeekStep(back, plans, reason)


def moves_between(
    at: tuple[float, float, float],
    to: tuple[float, float, float],
    zigzag_rad: float = ZIGZAG_RAD,
) -> tuple[MovePlan, ...]:
    """The moves from ``at`` to ``to`` (closer m, sideways m, turned rad, from the aligned
    pose): turn first, then closer or back, then sideways (two zig-zag moves, turning by
    ``zigzag_rad``: a smaller angle turns less, so the turns' errors swing the coil less, and
    drives farther back and forth)."""
    plans: list[MovePlan] = []
    turn = to[2] - at[2]
    if abs(turn) > 1e-9:
        plans.append(MovePlan(turn, 0.0, 0.0))
    closer = to[0] - at[0]
    if abs(closer) > 1e-9:
        plans.append(MovePlan(0.0, closer, 0.0))
    side = to[1] - at[1]
    if abs(side) > 1e-9:
        # The zig-zag runs in the robot's frame, turned by to[2] from the aligned pose; so far
        # within the range (10 deg) its sideways share is cos(10 deg) = 0.98 of the aligned
        # frame's, and the search reads the current after it anyway.
        angle = -math.copysign(zigzag_rad, side)
        length = abs(side) / (2 * math.sin(zigzag_rad))
        plans += [MovePlan(angle, -length, -angle), MovePlan(-angle, length, angle)]
    return tuple(plans)
