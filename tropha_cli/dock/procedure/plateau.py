"""Centring on the current's plateau: after the current-seeking, find the coils' centre
sideways where the current alone cannot say it (issue: dock where the current is). Pure: a
reading and a position in, where to go next out, like the rest of the procedure.

A charger that limits its current reads the same over a whole region of offsets: tropha's
simulated pair gives 0.5 A from centred to about 11 mm sideways at the 5 mm docking gap, so a
search for the current's maximum ends at once anywhere in that region, and a camera mount that
is off by 10 mm leaves the coils 10 mm apart while charging "at the peak". Off centre, the
coupling is lower (the transmitter works harder for the same current) and a push of a few
millimetres stops the charge. The region's sideways edges are sharp (the current falls by
about 0.07 A per mm past them) and lie symmetric about the coils' centre, so the centre is
halfway between them.

The search steps sideways (``step_mm``) until a reading falls ``edge_drop_a`` below the
plateau's (the first reading), halves the bracket between the farthest reading on the plateau
and the nearest past it until it is ``edge_mm`` wide (up to four times that when the base did
not make the last, smaller, move: some bases do not move at all for a millimetre), takes its
middle as the edge, does the same on the other side, and goes to the two edges' middle. Where
it cannot find both edges (none within ``range_mm``, or its probes or seconds spent) it goes
back to where it started: the marker's (or the current-seeking's) pose, charging as before.
Yaw has no such edge inside the region the coils tolerate (the simulated coupling even rises
slightly with yaw at that gap), so the heading is the one the marker docks with.

Where the coil is at each reading is measured, not counted: the procedure looks at the marker
after every move and gives the coil's sideways position in the dock frame. A camera mount that
is off shifts every such position by about the same amount (it rotates a displacement by the
mount's yaw error: 2 deg changes a 10 mm move by 0.03 mm), so the edges and their middle are
where the marker puts them relative to each other, while dead reckoning over the search's
dozen zig-zags would drift by millimetres (each turn is off by about 1 % of itself, and the
coil, 0.18 m ahead of the wheels, swings by that times its distance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from tropha_cli.dock.procedure.current_seek import moves_between
from tropha_cli.geometry.motion import MovePlan
from tropha_cli.geometry.transforms import Pose2D, wrap_angle

STALLED_BRACKETS = 4  # a bracket the base cannot halve is taken up to this many edge_mm wide


@dataclass(frozen=True)
class PlateauConfig:
    """Whether to centre, and the centring's steps and bounds (see the module docstring)."""

    on: bool = False
    step_mm: float = 8.0
    edge_mm: float = 1.0  # an edge is known to within half this
    edge_drop_a: float = 0.02  # a reading this far below the plateau is past its edge (10 x noise)
    # The search stays this close to where it started (a bumped mount leaves the coils up to
    # ~12 mm off, and a plateau at a 1 mm gap reaches ~16 mm from its centre)
    range_mm: float = 35.0
    probes: int = 22  # readings at most, each after a move and a look at the marker
    time_s: float = 40.0
    end_tol_mm: float = 0.5  # the end is reached within this; else moved to again, twice at most
    # The sideways moves' zig-zag angle: the turns' errors are measured and undone on the next
    # move, the drives' (1 % of a leg, longer the smaller the angle) change the gap
    zigzag_deg: float = 10.0


@dataclass(frozen=True)
class Plateau:
    """Where a centring stands: the plateau's current, the coil's sideways position where it
    started (m, dock frame), the side it looks for an edge on (+1 left, then -1) with its
    bracket, the edges found, what it has spent, and once both edges are known (or it gave
    up) where it ends and why."""

    started_ns: int
    level_a: float
    origin_m: float
    side: int = 1
    on_m: float = 0.0  # the farthest reading on the plateau towards ``side``
    off_m: float | None = None  # the nearest reading past the edge on ``side``
    edges_m: tuple[float, ...] = ()
    probes: int = 0
    last_m: float = 0.0  # where the last reading was
    asked_m: float | None = None  # where the coil was then asked to go
    goal_m: float | None = None  # where it ends: the edges' middle, or where it started
    goal_tries: int = 0
    why: str = ""  # why it goes to its goal
    ended: str = ""  # why the centring ended ('' while it goes on)


@dataclass(frozen=True)
class PlateauStep:
    """What the centring does after a reading: go to the coil's sideways position ``to_m`` (and
    why), or nothing once ``plateau.ended``."""

    plateau: Plateau
    to_m: float | None = None
    reason: str = ""


def start(current_a: float, t_ns: int, at_m: float) -> Plateau:
    """A centring from where the coil stands (``at_m`` sideways), charging at ``current_a``."""
    return Plateau(t_ns, current_a, at_m, on_m=at_m)


def step(
    p: Plateau, current_a: float, at_m: float, t_ns: int, cfg: PlateauConfig, time_s: float
) -> PlateauStep:
    """The centring's next position after reading ``current_a`` with the coil at ``at_m``;
    ``time_s`` is the time it may take (the charge phase's own limit may be nearer than
    ``cfg.time_s``)."""
    # A base that cannot make a move this small (it drives whole encoder ticks, or not at
    # all below its slowest speed) moved the coil less than half of what was asked: the bracket
    # cannot be halved further, and is taken as it is when within STALLED_BRACKETS of its width
    # (the Create 2 in the loop does not move for 1.2 mm: a 2.3 mm bracket stayed one).
    stalled = p.asked_m is not None and abs(at_m - p.last_m) < 0.5 * abs(p.asked_m - p.last_m)
    p = replace(p, probes=p.probes + 1, last_m=at_m)
    if p.goal_m is not None:
        return _towards_goal(p, at_m, cfg)
    if current_a >= p.level_a - cfg.edge_drop_a:
        if p.side * (at_m - p.on_m) > 0:
            p = replace(p, on_m=at_m)
    elif p.off_m is None or p.side * (at_m - p.off_m) < 0:
        p = replace(p, off_m=at_m)
    step_m, edge_m, range_m = cfg.step_mm / 1000, cfg.edge_mm / 1000, cfg.range_mm / 1000
    widest_m = edge_m * (STALLED_BRACKETS if stalled else 1)
    while p.off_m is not None and p.side * (p.off_m - p.on_m) <= widest_m + 1e-12:
        p = replace(p, edges_m=(*p.edges_m, (p.on_m + p.off_m) / 2), off_m=None)
        if len(p.edges_m) == 2:
            lo, hi = sorted(e - p.origin_m for e in p.edges_m)
            centre = p.origin_m + (lo + hi) / 2
            why = (
                f"the current's plateau spans {lo * 1000:+.1f} to {hi * 1000:+.1f} mm "
                f"sideways: centred at {(centre - p.origin_m) * 1000:+.1f} mm"
            )
            return _to_goal(p, centre, why, at_m, "there")
        p = replace(p, side=-p.side, on_m=p.origin_m)  # the other side, from where it started
    if (t_ns - p.started_ns) / 1e9 >= time_s:
        return _to_goal(p, p.origin_m, f"no time left ({time_s:.0f} s) before both edges", at_m)
    if p.probes >= cfg.probes:
        return _to_goal(p, p.origin_m, f"no probes left ({cfg.probes}) before both edges", at_m)
    if p.off_m is None:
        reach = p.side * (p.on_m - p.origin_m)
        if reach >= range_m - 1e-12:
            why = f"no edge within {cfg.range_mm:g} mm on the {_side(p.side)}"
            return _to_goal(p, p.origin_m, why, at_m)
        to = p.origin_m + p.side * min(reach + step_m, range_m)  # the last step ends at the range
        what = f"step {_side(p.side)} to {(to - p.origin_m) * 1000:+.1f} mm"
    else:
        to = (p.on_m + p.off_m) / 2
        what = f"halve the edge's bracket: {(to - p.origin_m) * 1000:+.1f} mm"
    reason = f"centring on the current's plateau ({p.level_a:.3f} A): {what}"
    return PlateauStep(replace(p, asked_m=to), to, reason)


def _to_goal(
    p: Plateau, goal_m: float, why: str, at_m: float, where: str = "back to where it started"
) -> PlateauStep:
    """Both edges known, or given up: go to ``goal_m`` (the middle, or where it started)."""
    p = replace(p, goal_m=goal_m, why=why)
    if abs(at_m - goal_m) * 1000 <= 1e-6:
        return PlateauStep(replace(p, ended=why))
    return PlateauStep(p, goal_m, f"centring: {why}; {where}")


def _towards_goal(p: Plateau, at_m: float, cfg: PlateauConfig) -> PlateauStep:
    """At the goal within ``end_tol_mm`` (or moved there twice again): ended; else once more."""
    assert p.goal_m is not None
    off_mm = (at_m - p.goal_m) * 1000
    if abs(off_mm) <= cfg.end_tol_mm or p.goal_tries >= 2:
        return PlateauStep(replace(p, ended=f"{p.why} ({off_mm:+.1f} mm from it)"))
    p = replace(p, goal_tries=p.goal_tries + 1)
    return PlateauStep(p, p.goal_m, f"centring: {off_mm:+.1f} mm from its end; move again")


def _side(side: int) -> str:
    return "left" if side > 0 else "right"


# -- as the procedure runs it: positions from the marker, moves to them ----------------------
# A correction smaller than these is not worth a move of its own (a turn's error is about
# 1 % of it, a drive's 1 % of its length).
MIN_TURN_RAD = math.radians(0.2)
MIN_DRIVE_M = 0.0003


@dataclass(frozen=True)
class Centring:
    """The centring as the procedure runs it: the search, the base's distance and heading it
    keeps in the dock frame (``hold``: the gap it started at, the dock's heading), and where
    the marker put the base since the last move (None: look first); ``ended`` also when it
    ends without a search."""

    hold: Pose2D | None = None
    search: Plateau | None = None
    stance: Pose2D | None = None
    ended: str = ""

    @property
    def done(self) -> str:
        """Why the centring ended ('' while it goes on)."""
        return self.ended or (self.search.ended if self.search is not None else "")


def coil_sideways_m(stance: Pose2D, coil_x_m: float) -> float:
    """Where the transmitter coil (``coil_x_m`` ahead of the base) is sideways in the dock frame,
    the base at ``stance``."""
    return stance.compose(Pose2D(coil_x_m, 0.0, 0.0)).y_m


def moves_to(
    stance: Pose2D, hold: Pose2D, to_m: float, coil_x_m: float, cfg: PlateauConfig
) -> tuple[MovePlan, ...]:
    """The moves from ``stance`` that put the coil ``to_m`` sideways in the dock frame, the base
    at ``hold``'s distance and heading: a turn and a drive (one move), then a sideways zig-zag
    (in the frame after the turn); a part too small to be worth a move is left out (a turn left out keeps the
    heading it has, and the base's sideways target is the coil's at that heading)."""
    heading = hold.theta_rad
    if abs(wrap_angle(heading - stance.theta_rad)) < MIN_TURN_RAD:
        heading = stance.theta_rad
    target = Pose2D(hold.x_m, to_m - coil_x_m * math.sin(heading), heading)
    rel = stance.inverse().compose(target)  # the target in the robot frame now
    turn = rel.theta_rad
    after = Pose2D(0.0, 0.0, turn).inverse().compose(rel)
    closer = after.x_m if abs(after.x_m) >= MIN_DRIVE_M else 0.0
    side = after.y_m if abs(after.y_m) >= MIN_DRIVE_M else 0.0
    first = (MovePlan(turn, closer, 0.0),) if turn or closer else ()  # one move for both
    return first + moves_between((0.0, 0.0, 0.0), (0.0, side, 0.0), math.radians(cfg.zigzag_deg))
