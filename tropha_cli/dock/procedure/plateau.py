"""Centring on the current's plateau: after the current-seeking, find the coils' centre
sideways where the current alone cannot say it (issue: dock where the current is). Pure: a
reading in, a decision out, like the rest of the procedure.

A charger that limits its current reads the same over a whole region of offsets: tropha's
simulated pair gives 0.5 A from centred to about 11 mm sideways at the 5 mm docking gap, so a
search for the current's maximum ends at once anywhere in that region, and a camera mount that
is off by 10 mm leaves the coils 10 mm apart while charging "at the peak". Off centre, the
coupling is lower (the transmitter works harder for the same current) and a push of a few
millimetres stops the charge. The region's sideways edges are sharp (the current falls by
about 0.07 A per mm past them) and lie symmetric about the coils' centre, so the centre is
halfway between them.

The search steps sideways (``step_mm``) until a reading falls ``edge_drop_a`` below the
plateau's (the first reading), halves the bracket between the last reading on the plateau and
the first past it until it is ``edge_mm`` wide, takes its middle as the edge, does the same on
the other side, and ends at the two edges' middle. Where it cannot find both edges (none within
``range_mm``, or its moves or seconds spent) it goes back to where it started: the marker's (or
the current-seeking's) pose, charging as before. Yaw has no such edge inside the region the
coils tolerate (the simulated coupling even rises slightly with yaw at that gap), so the
heading stays as the marker left it.

Positions are sideways metres from where the search started; the moves are the
current-seeking's zig-zags (``current_seek.moves_between``), which keep heading and distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from tropha_cli.dock.procedure.current_seek import moves_between
from tropha_cli.geometry.motion import MovePlan


@dataclass(frozen=True)
class PlateauConfig:
    """Whether to centre, and the centring's steps and bounds (see the module docstring)."""

    on: bool = False
    step_mm: float = 8.0
    edge_mm: float = 1.0  # an edge is known to within half this
    edge_drop_a: float = 0.02  # a reading this far below the plateau is past its edge (10 x noise)
    range_mm: float = 35.0  # the search stays this close to where it started (a bumped mount
    # leaves the coils up to ~12 mm off, and a plateau at a 1 mm gap reaches ~16 mm from its centre)
    moves: int = 30  # micro-moves at most (a sideways probe is two)
    time_s: float = 40.0
    # The sideways moves' zig-zag angle: small, as the search makes many (a base's turn is off
    # by about 1 % of it, and the coil, ahead of the wheels, swings by that times its distance)
    zigzag_deg: float = 5.0


@dataclass(frozen=True)
class Plateau:
    """Where a centring stands: the plateau's current, where the robot is, the side it looks
    for an edge on (+1, then -1) with its bracket, the edges found, what it has spent."""

    started_ns: int
    level_a: float
    at_m: float = 0.0
    side: int = 1
    on_m: float = 0.0  # the farthest reading on the plateau towards ``side``
    off_m: float | None = None  # the nearest reading past the edge on ``side``
    edges_m: tuple[float, ...] = ()
    moves: int = 0
    ended: str = ""  # why the centring ended ('' while it goes on)


@dataclass(frozen=True)
class PlateauStep:
    """What the centring does after a reading: moves (and why); ``plateau.ended`` once done."""

    plateau: Plateau
    plans: tuple[MovePlan, ...] = ()
    reason: str = ""


def start(current_a: float, t_ns: int) -> Plateau:
    """A centring from where the robot stands, charging at ``current_a`` (the plateau's)."""
    return Plateau(t_ns, current_a)


def step(p: Plateau, current_a: float, t_ns: int, cfg: PlateauConfig, time_s: float) -> PlateauStep:
    """The centring's next move after reading ``current_a`` at ``p.at_m``; ``time_s`` is the
    time it may take (the charge phase's own limit may be nearer than ``cfg.time_s``)."""
    if current_a >= p.level_a - cfg.edge_drop_a:
        if p.side * p.at_m > p.side * p.on_m:
            p = replace(p, on_m=p.at_m)
    elif p.off_m is None or p.side * p.at_m < p.side * p.off_m:
        p = replace(p, off_m=p.at_m)
    step_m, edge_m = cfg.step_mm / 1000, cfg.edge_mm / 1000
    while p.off_m is not None and abs(p.off_m - p.on_m) <= edge_m + 1e-12:
        p = replace(p, edges_m=(*p.edges_m, (p.on_m + p.off_m) / 2), off_m=None)
        if len(p.edges_m) == 2:
            centre = sum(p.edges_m) / 2
            lo, hi = sorted(p.edges_m)
            why = (
                f"the current's plateau spans {lo * 1000:+.1f} to {hi * 1000:+.1f} mm "
                f"sideways: centred at {centre * 1000:+.1f} mm"
            )
            return _end(p, centre, cfg, why)
        p = replace(p, side=-p.side, on_m=0.0)  # the other side, from where it started
    if (t_ns - p.started_ns) / 1e9 >= time_s:
        return _end(p, 0.0, cfg, f"no time left ({time_s:.0f} s) before both edges were found")
    if p.off_m is None:
        range_m = cfg.range_mm / 1000
        if p.side * p.on_m >= range_m - 1e-12:
            return _end(p, 0.0, cfg, f"no edge within {cfg.range_mm:g} mm on the {_side(p.side)}")
        to = p.side * min(p.side * p.on_m + step_m, range_m)  # the last step ends at the range
        what = f"step {_side(p.side)} to {to * 1000:+.1f} mm"
    else:
        to = (p.on_m + p.off_m) / 2
        what = f"halve the edge's bracket: {to * 1000:+.1f} mm"
    zigzag_rad = math.radians(cfg.zigzag_deg)
    plans = moves_between(_pose(p.at_m), _pose(to), zigzag_rad)
    if p.moves + len(plans) + len(moves_between(_pose(to), _pose(0.0), zigzag_rad)) > cfg.moves:
        return _end(p, 0.0, cfg, f"no moves left ({cfg.moves}) before both edges were found")
    reason = f"centring on the current's plateau ({p.level_a:.3f} A): {what}"
    return PlateauStep(replace(p, at_m=to, moves=p.moves + len(plans)), plans, reason)


def _end(p: Plateau, to_m: float, cfg: PlateauConfig, why: str) -> PlateauStep:
    """End the centring at ``to_m`` (the centre, or where it started)."""
    plans = moves_between(_pose(p.at_m), _pose(to_m), math.radians(cfg.zigzag_deg))
    ended = replace(p, at_m=to_m, moves=p.moves + len(plans), ended=why)
    where = "there" if to_m else "back to where it started"
    return PlateauStep(ended, plans, f"centring ends: {why}; {where}" if plans else "")


def _pose(sideways_m: float) -> tuple[float, float, float]:
    return (0.0, sideways_m, 0.0)


def _side(side: int) -> str:
    return "left" if side > 0 else "right"
