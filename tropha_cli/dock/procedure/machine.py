"""The docking procedure (paper Fig. 1 and Fig. 9) as one pure state machine.

``step(state, observation) -> (state, command)`` with no I/O and no clock: the simulated world,
a replayed log and a live robot all run this same function (docs/design.md, "The procedure").
The runner executes each command (look, move, switch the charger) and feeds back what it got.

Phases:
- ``identify``: score the image against the bank and fuse it in the grid filter; below the
  degree-of-belief threshold (or with too little evidence in the image), orbit one viewpoint step
  counter-clockwise around the receiver and look again; a full turn without acceptance fails
  with ``recognition_failed``.
- ``coil_side``: from the accepted type and (continuous) viewpoint, the receiver's pose follows;
  orbit the shorter way round to a staging pose in front of its coil side.
- ``marker``: look for the marker; if it is not seen, a bounded search of small turns and a step
  back, then ``marker_not_found``.
- ``align``: the alignment step (``tropha_cli.dock.procedure.alignment_step``: Eq. 5, rotate / go-straight /
  rotate, re-measure); on failure back off to staging and retry, up to ``retries``.
- ``charge``: enable the charger; the current must reach ``min_current_a`` within
  ``charge_timeout_s``, else disable, back off and re-align (a retry), then
  ``charge_not_started``.
- ``docked``, or ``failed`` with a code of FAILURE_CODES. Every phase has a timeout.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any, TypeVar

import numpy as np

from tropha_cli.bank.scoring import RANSAC_METHODS
from tropha_cli.dock.procedure import current_seek
from tropha_cli.dock.procedure import plateau as plateau_search
from tropha_cli.dock.procedure.alignment_step import DockConfig, DockState
from tropha_cli.dock.procedure.alignment_step import Done as AlignDone
from tropha_cli.dock.procedure.alignment_step import Fail as AlignFail
from tropha_cli.dock.procedure.alignment_step import step as align_step
from tropha_cli.dock.procedure.current_seek import Seek, SeekConfig
from tropha_cli.dock.procedure.perception import ReceiverSighting
from tropha_cli.dock.procedure.plateau import Centring, PlateauConfig
from tropha_cli.dock.procedure.receivers import ReceiverType, Transmitter
from tropha_cli.estimate.grid_filter import (
    DOB_THRESHOLD,
    MIN_VIEWS,
    SIDE_ODDS,
    GridFilter,
    motion_kernel,
)
from tropha_cli.estimate.tracking import accepts
from tropha_cli.estimate.viewpoint import (
    DEFAULT_VIEW_CUES,
    FIXED_WEIGHT_CUES,
    ViewCues,
    ViewOffsets,
    ViewpointFuser,
    is_settled,
)
from tropha_cli.geometry.docking import docking_offset
from tropha_cli.geometry.motion import MovePlan, plan_move
from tropha_cli.geometry.orbit import around_angle, orbit_plan, receiver_from_view
from tropha_cli.geometry.transforms import Pose2D, wrap_angle
from tropha_cli.vision.marker import MarkerPose

IDENTIFY, COIL_SIDE, MARKER, ALIGN, CHARGE = "identify", "coil_side", "marker", "align", "charge"
# After docking: charge until a target (--charge-until), then undock (--undock)
HOLD, UNDOCK = "hold", "undock"
PHASES = (IDENTIFY, COIL_SIDE, MARKER, ALIGN, CHARGE, HOLD, UNDOCK)
DOCKED = "docked"
UNDOCKED = "undocked"  # a success too: charged (if asked) and backed off to the staging distance
OFF_CURRENT_A = 0.01  # below this the charger is off
INTERRUPTED = "interrupted"  # the runner's stop on Ctrl-C, not a decision of the procedure's
FAILURE_CODES = (
    "recognition_failed",
    "marker_not_found",
    "alignment_failed",
    "charge_not_started",
    "timeout",
    INTERRUPTED,
    "hardware_fault",
    "charger_not_off",  # undocking: the current did not stop within charger_off_s
    "no_battery_reading",  # asked to charge to a battery share the charger does not report
)
# The bounded marker search: small turns either way, back to the start heading and a step
# closer (the marker is small: beyond about 0.6 m its squares are too few pixels to find), then
# wider turns. Net turn 0, so a failed search ends facing where it began.
SEARCH_MOVES = (
    MovePlan(math.radians(15.0), 0.0, 0.0),
    MovePlan(math.radians(-30.0), 0.0, 0.0),
    MovePlan(math.radians(15.0), 0.10, 0.0),
    MovePlan(math.radians(25.0), 0.0, 0.0),
    MovePlan(math.radians(-50.0), 0.0, 0.0),
    MovePlan(math.radians(25.0), 0.0, 0.0),
)
# Backing off when the marker was lost and no offset is known: straight back.
BLIND_BACKOFF = MovePlan(0.0, -0.15, 0.0)


@dataclass(frozen=True)
class PhaseTimeouts:
    """Seconds each phase may take (in the observations' clock: simulated, logged or wall)."""

    identify: float = 300.0
    coil_side: float = 120.0
    marker: float = 60.0
    align: float = 180.0
    charge: float = 60.0
    hold: float = 7 * 24 * 3600.0  # charge-until's own target ends it
    undock: float = 30.0  # Nav2 UndockRobot's max_undocking_time

    def of(self, phase: str) -> float:
        return float(getattr(self, phase))


@dataclass(frozen=True)
class ChargeUntil:
    """When a docked run has charged enough: after ``time_s`` seconds of charging,
    ``charge_ah`` amp-hours (the current integrated), or the receiver's battery at
    ``battery_share`` (0..1, as the charger reports it), whichever comes first (0: not that)."""

    time_s: float = 0.0
    charge_ah: float = 0.0
    battery_share: float = 0.0

    @property
    def any(self) -> bool:
        return self.time_s > 0 or self.charge_ah > 0 or self.battery_share > 0

    def text(self) -> str:
        parts = (
            [f"{self.time_s:g} s"] * (self.time_s > 0)
            + [f"{self.charge_ah:g} Ah"] * (self.charge_ah > 0)
            + [f"{self.battery_share * 100:g} % battery"] * (self.battery_share > 0)
        )
        return " or ".join(parts)

    def reached(self, elapsed_s: float, charged_ah: float, battery_share: float | None) -> bool:
        return (
            (self.time_s > 0 and elapsed_s >= self.time_s)
            or (self.charge_ah > 0 and charged_ah >= self.charge_ah)
            or (
                self.battery_share > 0
                and battery_share is not None
                and battery_share >= self.battery_share
            )
        )


@dataclass(frozen=True)
class ProcedureConfig:
    """The procedure's settings; the defaults are the measured ones (README, docking)."""

    threshold: float = DOB_THRESHOLD
    min_views: int = MIN_VIEWS  # images fused before accepting (estimate/grid_filter.py)
    # The estimate's side against the likeliest other before accepting (estimate/grid_filter.py;
    # 0: off, as in older logs)
    min_side_odds: float = SIDE_ODDS
    # The viewpoint the coil side is reached by: fused over the orbit's images (as `bank track`,
    # estimate/viewpoint.py's ViewpointFuser), or the accepted image's own (older logs).
    fuse_views: bool = True
    # The fused viewpoint is the posterior's mean over the estimate's side (ViewpointFuser.
    # fused_view_deg, as `bank track`); False: the estimate's own state's (older logs).
    view_side_mean: bool = True
    # Accept once the images also agree on the viewpoint, or at the last view of the turn
    # (estimate/tracking.py, ``accepts``); False: on the degree of belief alone (older logs).
    settle_views: bool = True
    # How each image's viewpoint offsets are read from its bank scores (estimate/viewpoint.py).
    view_cues: ViewCues = DEFAULT_VIEW_CUES
    # How the bank match verifies its shortlist (bank/scoring.py, RANSAC_METHODS): a log replays
    # with the method it ran with ("ransac" before the setting existed).
    ransac: str = "usac_fast"
    step_deg: float = 45.0  # the orbit step while identifying (paper: 45 degrees)
    motion_error_deg: float = 10.0
    # Acceptance needs this many RANSAC inliers for the estimate in the image that reached the
    # threshold: a degree of belief alone is a ratio, and a receiver that is not in the bank
    # can give one state 8 inliers and the rest 1.
    min_inliers: int = 12
    assumed_range_m: float = 1.0  # where the receiver is taken to be before any match places it
    # A bank match that puts the receiver outside this range is a bad match (a receiver that is
    # not in the bank can give 12 inliers and a homography that says 17 m): its place is ignored.
    min_range_m: float = 0.25
    max_range_m: float = 3.0
    max_orbit_step_deg: float = 45.0  # orbit steps on the way to the coil side
    staging_m: float = 0.25  # staging pose: this far back from the dock along the coil axis
    # At the staging pose the receiver is looked at again (its coil side is a bank view, so the
    # viewpoint is known better there than from the first, oblique views) and the staging pose
    # corrected, at most this many times, until it is within these distances.
    refine_looks: int = 2
    refine_tol_m: float = 0.03
    refine_tol_deg: float = 3.0
    retries: int = 3  # as Nav2's docking server
    marker_timeout_ms: float = 80.0
    alignment: DockConfig = DockConfig()
    min_current_a: float = 0.45
    charge_settle_s: float = 0.5
    charge_timeout_s: float = 3.0
    # After the alignment, a current below min_current_a starts a search for the current's
    # maximum with small moves (current_seek.py); moves 0: off, as in older logs.
    seek: SeekConfig = SeekConfig()
    # Charging on the current's plateau, find its sideways edges and end at their middle
    # (plateau.py); off unless asked (--centre-on-plateau), as in older logs.
    plateau: PlateauConfig = PlateauConfig()
    # Charge until this (none: report docked at the first good current), watching the current
    # every hold_check_s; then undock (off, checked within charger_off_s, back off to staging)
    charge_until: ChargeUntil = field(default_factory=lambda: ChargeUntil())
    hold_check_s: float = 5.0
    undock: bool = False
    undock_only: bool = False  # the run is an undocking alone, of a robot left docked
    charger_off_s: float = 2.0
    timeouts: PhaseTimeouts = PhaseTimeouts()

    def to_json(self) -> dict[str, Any]:
        a = self.alignment
        return {
            **{key: getattr(self, key) for key in _PLAIN_NUMBERS},
            "min_views": self.min_views,
            "min_side_odds": self.min_side_odds,
            "fuse_views": self.fuse_views,
            "view_side_mean": self.view_side_mean,
            "settle_views": self.settle_views,
            "view_cues": self.view_cues.to_json(),
            "ransac": self.ransac,
            "refine_tol_mm": self.refine_tol_m * 1000,
            "position_tol_mm": a.position_tol_m * 1000,
            "heading_tol_deg": math.degrees(a.heading_tol_rad),
            "max_moves": a.max_moves,
            "seek": asdict(self.seek),
            "plateau": asdict(self.plateau),
            "charge_until": asdict(self.charge_until),
            "hold_check_s": self.hold_check_s,
            "undock": self.undock,
            "undock_only": self.undock_only,
            "charger_off_s": self.charger_off_s,
            "timeouts_s": {p: self.timeouts.of(p) for p in PHASES},
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> ProcedureConfig:
        """The settings ``to_json`` wrote (a log's ``tropha.settings``).

        A setting the log does not have (an older tropha wrote it) takes today's default, except
        ``min_views``: before it existed every run accepted on one image, so an old log replays
        with 1; ``fuse_views``: before it existed the viewpoint was the accepted image's own;
        ``view_side_mean``: before it the fused viewpoint was the estimate's own state's;
        ``settle_views``: before it the degree of belief alone accepted; ``view_cues``:
        before them the homography cue had a fixed weight; ``min_side_odds``: before it no
        side test (0); ``ransac``: before it the classic RANSAC verified the bank matches;
        ``seek``: before it no current-seeking search (0 moves); and ``plateau``: before it no
        centring on the plateau.
        """
        d = cls()
        a = d.alignment

        def get(key: str, default: float) -> float:
            return float(data.get(key, default))

        alignment = replace(
            a,
            position_tol_m=get("position_tol_mm", a.position_tol_m * 1000) / 1000,
            heading_tol_rad=math.radians(get("heading_tol_deg", math.degrees(a.heading_tol_rad))),
            max_moves=int(get("max_moves", a.max_moves)),
        )
        timeouts = {p: d.timeouts.of(p) for p in PHASES}
        timeouts.update(
            {p: float(v) for p, v in data.get("timeouts_s", {}).items() if p in timeouts}
        )
        plain = {key: type(getattr(d, key))(get(key, getattr(d, key))) for key in _PLAIN_NUMBERS}
        return cls(
            **plain,
            min_views=int(get("min_views", 1)),
            min_side_odds=get("min_side_odds", 0.0),
            fuse_views=_flag(data.get("fuse_views", False), "fuse_views"),
            view_side_mean=_flag(data.get("view_side_mean", False), "view_side_mean"),
            settle_views=_flag(data.get("settle_views", False), "settle_views"),
            view_cues=(
                ViewCues.from_json(data["view_cues"]) if "view_cues" in data else FIXED_WEIGHT_CUES
            ),
            ransac=_choice(data.get("ransac", "ransac"), "ransac", RANSAC_METHODS),
            refine_tol_m=get("refine_tol_mm", d.refine_tol_m * 1000) / 1000,
            alignment=alignment,
            seek=_settings_table(SeekConfig, data.get("seek"), "seek", SeekConfig(moves=0)),
            plateau=_settings_table(PlateauConfig, data.get("plateau"), "plateau", PlateauConfig()),
            charge_until=ChargeUntil(
                **{
                    k: float(v)
                    for k, v in data.get("charge_until", {}).items()
                    if k in ("time_s", "charge_ah", "battery_share")
                }
            ),
            hold_check_s=get("hold_check_s", d.hold_check_s),
            undock=_flag(data.get("undock", False), "undock"),
            undock_only=_flag(data.get("undock_only", False), "undock_only"),
            charger_off_s=get("charger_off_s", d.charger_off_s),
            timeouts=PhaseTimeouts(**timeouts),
        )


# The settings a log keeps under their own names, as plain numbers (int or float as the field):
# one a log lacks takes today's default. The others (older logs' defaults differ from today's,
# or the log keeps them in other units) are written and read one by one.
_PLAIN_NUMBERS = (
    "threshold",
    "step_deg",
    "motion_error_deg",
    "min_inliers",
    "assumed_range_m",
    "min_range_m",
    "max_range_m",
    "max_orbit_step_deg",
    "staging_m",
    "refine_looks",
    "refine_tol_deg",
    "retries",
    "marker_timeout_ms",
    "min_current_a",
    "charge_settle_s",
    "charge_timeout_s",
)


_Table = TypeVar("_Table", SeekConfig, PlateauConfig)


def _settings_table(kind: type[_Table], data: Any, key: str, missing: _Table) -> _Table:
    """A log's table of settings ``key`` as ``kind``; ``missing`` where an older log has none,
    today's default for a field it lacks."""
    if data is None:
        return missing
    if not isinstance(data, Mapping):
        raise ValueError(f"{key} must be a table of settings, not {data!r}")
    default = kind()
    known = {f: data[f] for f in kind.__dataclass_fields__ if f in data}
    return kind(
        **{
            k: _flag(v, f"{key}.{k}")
            if isinstance(getattr(default, k), bool)
            else type(getattr(default, k))(v)
            for k, v in known.items()
        }
    )


def _choice(value: Any, key: str, choices: Mapping[str, Any]) -> str:
    if value not in choices:
        raise ValueError(f"setting {key} must be one of {', '.join(choices)}, not {value!r}")
    return str(value)


def _flag(value: Any, key: str) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"setting {key} must be true or false, not {value!r}")
    return value


@dataclass(frozen=True)
class Context:
    """What the procedure knows before it starts: receiver types, the transmitter, settings."""

    receivers: tuple[ReceiverType, ...]
    view_angles_deg: tuple[float, ...]  # the bank's viewpoints
    transmitter: Transmitter
    config: ProcedureConfig = ProcedureConfig()

    @property
    def spacing_rad(self) -> float:
        return 2 * math.pi / len(self.view_angles_deg)


# -- observations: what the runner got for the last command --------------------------------
@dataclass(frozen=True)
class Sighting:
    """An image scored against the bank (answer to ``Look("receiver")``)."""

    t_ns: int
    odometry: Pose2D
    receiver: ReceiverSighting


@dataclass(frozen=True)
class MarkerSeen:
    """An image searched for the marker (answer to ``Look("marker")``)."""

    t_ns: int
    odometry: Pose2D
    marker: MarkerPose


@dataclass(frozen=True)
class Moved:
    """A move was executed; the odometry after it (answer to ``Move``)."""

    t_ns: int
    odometry: Pose2D


@dataclass(frozen=True)
class ChargerRead:
    """The charger's receiver current after switching and waiting (answer to ``Charge``), and
    the receiver battery's state of charge (0..1) when the charger reports one."""

    t_ns: int
    current_a: float
    battery_share: float | None = None


Observation = Sighting | MarkerSeen | Moved | ChargerRead


# -- commands: what the base, camera or charger should do next -------------------------------
@dataclass(frozen=True)
class Look:
    """Take a picture and look for the receiver (``target = "receiver"``) or its marker."""

    phase: str
    reason: str
    target: str

    def to_json(self) -> dict[str, Any]:
        return {
            "command": "look",
            "phase": self.phase,
            "target": self.target,
            "reason": self.reason,
        }


@dataclass(frozen=True)
class Move:
    """Run a rotate / go-straight / rotate plan."""

    phase: str
    reason: str
    plan: MovePlan

    def to_json(self) -> dict[str, Any]:
        return {
            "command": "move",
            "phase": self.phase,
            "rotate1_deg": math.degrees(self.plan.rotate1_rad),
            "straight_mm": self.plan.straight_m * 1000,
            "rotate2_deg": math.degrees(self.plan.rotate2_rad),
            "reason": self.reason,
        }


@dataclass(frozen=True)
class Charge:
    """Switch the charger on or off, wait ``wait_s``, then read the current."""

    phase: str
    reason: str
    enable: bool
    wait_s: float

    def to_json(self) -> dict[str, Any]:
        return {
            "command": "charge",
            "phase": self.phase,
            "enable": self.enable,
            "wait_s": self.wait_s,
            "reason": self.reason,
        }


@dataclass(frozen=True)
class Finish:
    """The procedure ended: ``code`` is ``docked`` or one of FAILURE_CODES."""

    phase: str
    code: str
    message: str

    @property
    def docked(self) -> bool:
        """A success: docked (and charging), or docked, charged and undocked."""
        return self.code in (DOCKED, UNDOCKED)

    def to_json(self) -> dict[str, Any]:
        return {"command": "finish", "phase": self.phase, "code": self.code, "reason": self.message}


Command = Look | Move | Charge | Finish


@dataclass(frozen=True)
class Estimate:
    """The filter's estimate after an image: robot, viewpoint (bank index and continuous).

    view_spread_deg: how far the images fused so far disagree on the viewpoint
    (``ViewpointFuser.spread_deg``); NaN while they amount to one image, or when views are not
    fused.
    """

    robot: str
    view_index: int
    view_deg: float
    degree_of_belief: float
    inliers: int
    accepted: bool
    view_spread_deg: float = float("nan")


@dataclass(frozen=True)
class State:
    """The procedure's progress (immutable: each step returns a new one)."""

    context: Context = field(repr=False)
    phase: str = IDENTIFY
    phase_start_ns: int | None = None
    posterior: np.ndarray | None = field(default=None, repr=False)
    # The images' viewpoint offsets, each with the views moved since (ViewpointFuser.history)
    view_history: tuple[tuple[int, ViewOffsets], ...] = field(default=(), repr=False)
    pending_views: int = 0  # orbit steps since the last fused image
    views_fused: int = 0  # images the posterior holds
    # Whether an estimate of this search was confident already (estimate/tracking.py, accepts)
    was_confident: bool = False
    orbited_rad: float = 0.0
    receiver_xy: tuple[float, float] | None = None  # the receiver's centre in odom
    estimate: Estimate | None = None
    receiver_pose: Pose2D | None = None  # in odom, once accepted
    route: tuple[Pose2D, ...] = ()  # waypoints to the staging pose, in odom
    receiver: ReceiverType | None = None
    search_step: int = 0
    refinements: int = 0
    align: DockState | None = field(default=None, repr=False)
    retries: int = 0
    backing_off: bool = False
    last_offset: Pose2D | None = None  # the docking pose in the robot frame, last measured
    charge_start_ns: int | None = None
    alignment_moves: int = 0
    hold_start_ns: int | None = None  # when charging began (charge-until)
    last_read_ns: int | None = None  # the last charger reading while holding
    charged_ah: float = 0.0  # the current integrated while holding
    seek: Seek | None = None  # the current-seeking search, once started
    centring: Centring | None = None  # the centring on the current's plateau, once started
    pending: tuple[MovePlan, ...] = ()  # the rest of a search's moves (a sideways probe is two)


def start(context: Context) -> tuple[State, Command]:
    """The first state and command: look at the receiver (or, undocking alone, switch the
    charger off)."""
    if context.config.undock_only:
        return start_undock(context)
    return State(context), Look(IDENTIFY, "first view of the receiver", "receiver")


def step(state: State, obs: Observation) -> tuple[State, Command]:
    """Take what the last command brought back; return the next state and command."""
    if state.phase_start_ns is None:
        state = replace(state, phase_start_ns=obs.t_ns)
    limit_s = state.context.config.timeouts.of(state.phase)
    if (obs.t_ns - state.phase_start_ns) / 1e9 > limit_s:  # type: ignore[operator]
        return state, Finish(
            state.phase, "timeout", f"phase {state.phase} took longer than {limit_s:g} s"
        )
    handler = _HANDLERS.get((state.phase, type(obs)))
    if handler is None:
        raise ValueError(f"observation {type(obs).__name__} does not answer phase {state.phase}")
    return handler(state, obs)


def stop_with(state: State, code: str, message: str) -> Finish:
    """The final command when the runner stops the procedure (Ctrl-C, a device fault)."""
    return Finish(state.phase, code, message)


# -- identify ----------------------------------------------------------------------------
def _identify(state: State, obs: Sighting) -> tuple[State, Command]:
    ctx, cfg = state.context, state.context.config
    lik = obs.receiver.likelihood
    grid = GridFilter(
        *lik.shape,
        threshold=cfg.threshold,
        kernel=motion_kernel(cfg.motion_error_deg, math.degrees(ctx.spacing_rad)),
        min_views=cfg.min_views,
        min_side_odds=cfg.min_side_odds,
    )
    fuser = ViewpointFuser(ctx.view_angles_deg, state.view_history)
    if state.posterior is not None:
        grid.resume(state.posterior, state.views_fused)
        grid.predict(state.pending_views)
        fuser.move(state.pending_views)
    est = grid.update(lik)
    assert grid.posterior is not None
    receiver = ctx.receivers[est.robot]
    inliers = int(obs.receiver.inliers[est.robot, est.view])
    spread_deg = float("nan")
    offsets_deg = obs.receiver.view_offset_deg
    if offsets_deg is not None:
        # the weight of an image's offsets is its likelihood, as state_offsets gives them
        fuser.add(ViewOffsets(offsets_deg, lik))
    fused = cfg.fuse_views and offsets_deg is not None
    if fused:
        view_rad = math.radians(
            fuser.fused_view_deg(grid.posterior, est.robot, est.view, side_mean=cfg.view_side_mean)
        )
        spread_deg = fuser.spread_deg(est.robot, est.view)
    else:
        view_rad = _view_rad(obs.receiver, est.robot, est.view, ctx.view_angles_deg)
    confident = est.accepted and inliers >= cfg.min_inliers
    step_rad = math.radians(cfg.step_deg)
    last_view = state.orbited_rad + step_rad > 2 * math.pi + 1e-9
    accepted = confident
    if cfg.settle_views and fused:
        accepted = accepts(
            confident,
            state.was_confident,
            spread_deg,
            last_view=last_view,
            settled_deg=cfg.view_cues.settled_deg,
        )
    estimate = Estimate(
        receiver.name,
        est.view,
        math.degrees(view_rad),
        est.degree_of_belief,
        inliers,
        accepted,
        spread_deg,
    )
    xy = state.receiver_xy
    if _plausible(obs.receiver, cfg):
        assert obs.receiver.centre_xy_m is not None
        xy = _to_odom(obs.odometry, obs.receiver.centre_xy_m)
    elif xy is None:
        ahead = ctx.transmitter.mount.x_m + cfg.assumed_range_m
        xy = _to_odom(obs.odometry, (ahead, 0.0))
    state = replace(
        state,
        posterior=grid.posterior.copy(),
        view_history=fuser.history,
        pending_views=0,
        views_fused=grid.steps,
        was_confident=state.was_confident or confident,
        receiver_xy=xy,
        estimate=estimate,
    )
    if accepted:
        return _accept(state, obs.odometry, receiver, view_rad)
    if last_view:
        return state, Finish(
            IDENTIFY,
            "recognition_failed",
            f"no estimate accepted after a full turn around the receiver ({grid.steps} views); "
            f"the best was {receiver.name} at {estimate.view_deg:.0f} deg with degree of belief "
            f"{est.degree_of_belief:.2f} (threshold {cfg.threshold:g}) and {inliers} inliers "
            f"(at least {cfg.min_inliers} needed)" + _side_odds_text(est.side_odds, cfg),
        )
    step_views = max(1, round(step_rad / ctx.spacing_rad))
    state = replace(state, orbited_rad=state.orbited_rad + step_rad, pending_views=step_views)
    if est.degree_of_belief < cfg.threshold:
        why = (
            f"{estimate.robot} at {estimate.view_deg:.0f} deg, degree of belief "
            f"{est.degree_of_belief:.2f} < {cfg.threshold:g}"
        )
    elif grid.steps < cfg.min_views:
        why = (
            f"{estimate.robot} at {estimate.view_deg:.0f} deg, degree of belief "
            f"{est.degree_of_belief:.2f}, to be confirmed from another view "
            f"({grid.steps} of {cfg.min_views})"
        )
    elif est.side_odds < cfg.min_side_odds:
        why = (
            f"{estimate.robot} at {estimate.view_deg:.0f} deg, degree of belief "
            f"{est.degree_of_belief:.2f}, but another side of a receiver still fits"
            + _side_odds_text(est.side_odds, cfg)
        )
    elif not confident:
        why = f"{estimate.robot} reached the threshold on only {inliers} inliers"
    else:  # confident, but the images do not agree on the viewpoint yet
        why = (
            f"{estimate.robot} at {estimate.view_deg:.0f} deg, degree of belief "
            f"{est.degree_of_belief:.2f}, its viewpoint to be settled from another view "
            + (
                "(it rests on one image)"
                if math.isnan(spread_deg)
                else f"(the images disagree by {spread_deg:.0f} deg)"
            )
        )
    centre = _in_robot(obs.odometry, xy)
    return state, Move(IDENTIFY, f"orbit {cfg.step_deg:g} deg: {why}", orbit_plan(centre, step_rad))


def _side_odds_text(odds: float, cfg: ProcedureConfig) -> str:
    """The side odds for a reason text; nothing when the test is off (an older log's reasons
    must replay unchanged)."""
    if cfg.min_side_odds <= 0:
        return ""
    return f"; its side {odds:.1f} times as likely as any other (at least {cfg.min_side_odds:g})"


def _plausible(sighting: ReceiverSighting, cfg: ProcedureConfig) -> bool:
    """Whether a sighting places the receiver credibly: enough inliers, a sane range."""
    if sighting.centre_xy_m is None or sighting.best_inliers < cfg.min_inliers:
        return False
    return cfg.min_range_m <= math.hypot(*sighting.centre_xy_m) <= cfg.max_range_m


def _identify_moved(state: State, obs: Moved) -> tuple[State, Command]:
    return state, Look(IDENTIFY, "view from the next viewpoint", "receiver")


def _view_rad(
    sighting: ReceiverSighting, robot: int, view: int, angles_deg: tuple[float, ...]
) -> float:
    """The viewpoint (rad, 0..2 pi) between bank views: the bank view plus this image's offset."""
    offset_deg = 0.0
    if sighting.view_offset_deg is not None:
        offset_deg = float(sighting.view_offset_deg[robot, view])
    return math.radians((angles_deg[view] + offset_deg) % 360.0)


# -- go to the coil side -----------------------------------------------------------------------
def _accept(
    state: State, odometry: Pose2D, receiver: ReceiverType, view_rad: float
) -> tuple[State, Command]:
    ctx = state.context
    assert state.receiver_xy is not None
    camera_xy = _to_odom(odometry, (ctx.transmitter.mount.x_m, ctx.transmitter.mount.y_m))
    pose = receiver_from_view(state.receiver_xy, camera_xy, view_rad)
    staging = pose.compose(receiver.dock_pose(ctx.transmitter, ctx.config.staging_m))
    route = _route(state.receiver_xy, odometry, staging, ctx.config.max_orbit_step_deg)
    state = replace(
        state,
        phase=COIL_SIDE,
        phase_start_ns=None,
        receiver=receiver,
        receiver_pose=pose,
        route=route,
    )
    assert state.estimate is not None
    agreement = _agreement(state.estimate.view_spread_deg, ctx.config.view_cues)
    return _next_waypoint(
        state,
        odometry,
        f"accepted {receiver.name} seen from {state.estimate.view_deg:.0f} deg{agreement}; "
        f"coil side at {receiver.coil_view_deg:g} deg",
    )


def _agreement(spread_deg: float, cues: ViewCues) -> str:
    """How far the fused images agree on the viewpoint, for a reason text.

    Nothing when the views were not fused (an older log's reasons must replay unchanged) or the
    images amount to one. The wording is part of every logged decision: a change to it makes
    earlier logs disagree on replay, so it is kept here, apart from the CLI's messages.
    """
    if math.isnan(spread_deg):
        return ""
    if is_settled(spread_deg, cues.settled_deg):
        return f" (the images agree within {spread_deg:.0f} deg)"
    return f" (not settled: the images disagree by {spread_deg:.0f} deg)"


def _route(
    centre: tuple[float, float], odometry: Pose2D, staging: Pose2D, max_step_deg: float
) -> tuple[Pose2D, ...]:
    """Waypoints (odom) around the receiver at the current range, the shorter way, then staging."""
    here = around_angle(centre, (odometry.x_m, odometry.y_m))
    there = around_angle(centre, (staging.x_m, staging.y_m))
    delta = wrap_angle(there - here)
    n = math.ceil(abs(delta) / math.radians(max_step_deg) - 1e-9)
    radius = math.hypot(odometry.x_m - centre[0], odometry.y_m - centre[1])
    points = []
    for k in range(1, n):  # the last step goes straight to the staging pose
        a = here + delta * k / n
        x, y = centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a)
        points.append(Pose2D(x, y, math.atan2(centre[1] - y, centre[0] - x)))
    return (*points, staging)


def _next_waypoint(state: State, odometry: Pose2D, why: str) -> tuple[State, Command]:
    if not state.route:
        if state.refinements < state.context.config.refine_looks:
            return state, Look(
                COIL_SIDE, "at the staging pose: check the receiver's pose", "receiver"
            )
        return _to_marker(state)
    target, rest = state.route[0], state.route[1:]
    plan = plan_move(target.relative_to(odometry))
    what = "to the staging pose" if not rest else f"around the receiver ({len(rest)} more)"
    return replace(state, route=rest), Move(COIL_SIDE, f"{why}: {what}", plan)


def _coil_side_moved(state: State, obs: Moved) -> tuple[State, Command]:
    return _next_waypoint(state, obs.odometry, "on the way to the coil side")


def _coil_side_sighting(state: State, obs: Sighting) -> tuple[State, Command]:
    """Correct the staging pose from a view of the coil side (a bank view: well known)."""
    ctx, cfg = state.context, state.context.config
    receiver = state.receiver
    assert receiver is not None
    state = replace(state, refinements=state.refinements + 1)
    row = obs.receiver.inliers[receiver.index]
    view = int(np.argmax(row))
    centre = obs.receiver.centre_xy_m
    if (
        int(row[view]) < cfg.min_inliers
        or centre is None
        or obs.receiver.best != (receiver.index, view)
    ):
        return _to_marker(state)
    view_rad = _view_rad(obs.receiver, receiver.index, view, ctx.view_angles_deg)
    xy = _to_odom(obs.odometry, centre)
    camera_xy = _to_odom(obs.odometry, (ctx.transmitter.mount.x_m, ctx.transmitter.mount.y_m))
    pose = receiver_from_view(xy, camera_xy, view_rad)
    staging = pose.compose(receiver.dock_pose(ctx.transmitter, cfg.staging_m))
    error = staging.relative_to(obs.odometry)
    state = replace(state, receiver_xy=xy, receiver_pose=pose)
    if (
        error.distance_m <= cfg.refine_tol_m
        and abs(math.degrees(error.theta_rad)) <= cfg.refine_tol_deg
    ):
        return _to_marker(state)
    route = _route(xy, obs.odometry, staging, cfg.max_orbit_step_deg)
    state = replace(state, route=route)
    return _next_waypoint(
        state,
        obs.odometry,
        f"seen from {math.degrees(view_rad):.0f} deg: staging pose "
        f"{error.distance_m * 1000:.0f} mm, {math.degrees(error.theta_rad):+.1f} deg off",
    )


def _to_marker(state: State) -> tuple[State, Command]:
    state = replace(state, phase=MARKER, phase_start_ns=None, search_step=0)
    return state, Look(MARKER, "at the staging pose: find the marker", "marker")


# -- acquire the marker --------------------------------------------------------------------
def _marker(state: State, obs: MarkerSeen) -> tuple[State, Command]:
    receiver = state.receiver
    assert receiver is not None
    if obs.marker.found:
        align = _alignment(state.context, receiver)
        state = replace(state, phase=ALIGN, phase_start_ns=obs.t_ns, align=align)
        return _align(state, obs)
    timed_out = obs.marker.timed_out
    if state.search_step >= len(SEARCH_MOVES):
        cut = " (the last search was cut short by the detection time budget)" if timed_out else ""
        return state, Finish(
            MARKER,
            "marker_not_found",
            f"no {receiver.dock.marker} marker seen at the coil side of {receiver.name} after "
            f"{len(SEARCH_MOVES)} search moves{cut}",
        )
    plan = SEARCH_MOVES[state.search_step]
    state = replace(state, search_step=state.search_step + 1)
    return state, Move(
        MARKER, f"marker not in view: search move {state.search_step}/{len(SEARCH_MOVES)}", plan
    )


def _alignment(context: Context, receiver: ReceiverType) -> DockState:
    """A new alignment on ``receiver``'s reference, with the transmitter's mount now."""
    return DockState.from_reference(
        receiver.dock, context.config.alignment, context.transmitter.mount
    )


def _marker_moved(state: State, obs: Moved) -> tuple[State, Command]:
    return state, Look(MARKER, "look for the marker again", "marker")


# -- align ---------------------------------------------------------------------------------
def _align(state: State, obs: MarkerSeen) -> tuple[State, Command]:
    assert state.align is not None
    align, cmd = align_step(state.align, obs.marker)
    state = replace(state, align=align)
    if isinstance(cmd, AlignDone):
        return _to_charge(state, cmd.offset, f"aligned: {_offset_text(cmd.offset)}")
    if isinstance(cmd, AlignFail) and _within_seek(state.context.config, cmd.offset):
        # The marker cannot say better (a camera mount that is off moves it as the robot does
        # not expect), but the current can: charge, and let the search find the maximum.
        return _to_charge(state, cmd.offset, f"{cmd.reason}, within the current-seeking's reach")
    if isinstance(cmd, AlignFail):
        return _retry(
            replace(state, last_offset=cmd.offset), obs.odometry, cmd.reason, "alignment_failed"
        )
    state = replace(state, last_offset=cmd.offset, alignment_moves=state.alignment_moves + 1)
    return state, Move(ALIGN, f"offset {_offset_text(cmd.offset)}", cmd.plan)


def _to_charge(state: State, offset: Pose2D | None, why: str) -> tuple[State, Command]:
    state = replace(
        state,
        phase=CHARGE,
        phase_start_ns=None,
        last_offset=offset,
        charge_start_ns=None,
        backing_off=False,
    )
    return state, Charge(
        CHARGE, f"{why}; switch the charger on", True, state.context.config.charge_settle_s
    )


def _within_seek(cfg: ProcedureConfig, offset: Pose2D | None) -> bool:
    """Whether a failed alignment ended where the current-seeking search can take over."""
    return (
        cfg.seek.moves > 0
        and offset is not None
        and offset.distance_m * 1000 <= cfg.seek.range_mm
        and abs(math.degrees(offset.theta_rad)) <= cfg.seek.range_deg
    )


def _align_moved(state: State, obs: Moved) -> tuple[State, Command]:
    return state, Look(ALIGN, "re-measure the marker", "marker")


def _retry(state: State, odometry: Pose2D, reason: str, code: str) -> tuple[State, Command]:
    """Back off to staging and align again, or give up with ``code`` after the retries."""
    cfg = state.context.config
    if state.retries >= cfg.retries:
        return state, Finish(state.phase, code, f"{reason} (after {state.retries} retries)")
    receiver = state.receiver
    assert receiver is not None
    if state.last_offset is not None:
        staging = state.last_offset.compose(Pose2D(-cfg.staging_m, 0.0, 0.0))
        plan = plan_move(staging, allow_reverse=True)
    else:
        plan = BLIND_BACKOFF
    state = replace(
        state,
        phase=ALIGN,
        phase_start_ns=None,
        retries=state.retries + 1,
        align=_alignment(state.context, receiver),
        backing_off=False,
        seek=None,  # a new alignment, a new search
        centring=None,
        pending=(),
    )
    return state, Move(
        ALIGN, f"{reason}: back off to staging, retry {state.retries}/{cfg.retries}", plan
    )


# -- charge --------------------------------------------------------------------------------
def _charge(state: State, obs: ChargerRead) -> tuple[State, Command]:
    cfg = state.context.config
    if state.backing_off:
        return _retry(
            state,
            Pose2D(),
            f"charging current {obs.current_a:.3f} A stayed below {cfg.min_current_a:g} A",
            "charge_not_started",
        )
    started = obs.t_ns if state.charge_start_ns is None else state.charge_start_ns
    state = replace(state, charge_start_ns=started)
    centring = state.centring
    if centring is not None and not centring.done:
        state, centred = _centre(state, obs)
        if centred is not None:
            return state, centred
    seeking = cfg.seek.moves > 0 and not (state.seek is not None and state.seek.ended)
    if obs.current_a >= cfg.min_current_a and (not seeking or obs.current_a >= _seek_target_a(cfg)):
        if cfg.plateau.on and state.centring is None and obs.current_a >= _seek_target_a(cfg):
            state = replace(state, centring=Centring())
            return state, Look(
                CHARGE, "centring on the current's plateau: where the coil is", "marker"
            )
        sought = "" if state.seek is None else f" after {state.seek.moves} current-seeking moves"
        if state.centring is not None:
            sought += f"; {state.centring.done}"
        return _docked(
            state, obs, f"charging at {obs.current_a:.3f} A (>= {cfg.min_current_a:g} A){sought}"
        )
    if seeking:  # also from no current at all: the coils may be pushed together
        state, searched = _seek(state, obs)
        if searched is not None:
            return state, searched
        if obs.current_a >= cfg.min_current_a:  # the search ended where it stands: charging
            return _charge(state, obs)
    if (obs.t_ns - started) / 1e9 < cfg.charge_timeout_s:
        return state, Charge(
            CHARGE,
            f"current {obs.current_a:.3f} A < {cfg.min_current_a:g} A: wait",
            True,
            cfg.charge_settle_s,
        )
    return replace(state, backing_off=True), Charge(
        CHARGE,
        f"no charging current after {cfg.charge_timeout_s:g} s ({obs.current_a:.3f} A): "
        "switch off and re-align",
        False,
        0.0,
    )


def _seek(state: State, obs: ChargerRead) -> tuple[State, Command | None]:
    """The current-seeking search's next move; None once it has ended (then the charge is
    judged as without it: charging, or wait, then switch off and re-align)."""
    cfg = state.context.config
    target = _seek_target_a(cfg)
    seek = state.seek or current_seek.start(obs.current_a, obs.t_ns, target, cfg.seek)
    decided = current_seek.step(seek, obs.current_a, obs.t_ns, target, cfg.seek)
    return _search_moves(replace(state, seek=decided.seek), decided.plans, decided.reason)


def _centre(state: State, obs: ChargerRead) -> tuple[State, Command | None]:
    """The centring on the plateau's next move, the coil where the marker put it just before
    this reading; None once it has ended where it stands (then the charge is judged as without
    it). It may take what is left of the charge phase's time, less a reading's and a margin."""
    cfg, coil_x_m = state.context.config, state.context.transmitter.coil_x_m
    centring = state.centring
    assert centring is not None and centring.stance is not None and centring.hold is not None
    assert state.phase_start_ns is not None
    at_m = plateau_search.coil_sideways_m(centring.stance, coil_x_m)
    search = centring.search or plateau_search.start(obs.current_a, obs.t_ns, at_m)
    phase_left_s = (state.phase_start_ns - search.started_ns) / 1e9 + cfg.timeouts.charge - 5.0
    time_s = min(cfg.plateau.time_s, phase_left_s)
    decided = plateau_search.step(search, obs.current_a, at_m, obs.t_ns, cfg.plateau, time_s)
    if decided.to_m is None:
        return replace(state, centring=replace(centring, search=decided.plateau)), None
    plans = plateau_search.moves_to(
        centring.stance, centring.hold, decided.to_m, coil_x_m, cfg.plateau
    )
    state = replace(state, centring=replace(centring, search=decided.plateau, stance=None))
    if not plans:  # there already: look again
        return state, Look(CHARGE, f"{decided.reason} (there already)", "marker")
    return _search_moves(state, plans, decided.reason)


def _charge_marker(state: State, obs: MarkerSeen) -> tuple[State, Command]:
    """The centring's look at the marker: where the base stands in the dock frame, then read
    the current there; the marker out of view ends the centring where the robot stands."""
    centring, align = state.centring, state.align
    assert centring is not None and align is not None
    marker = obs.marker
    if not marker.found or marker.camera_T_marker is None:
        why = "the marker went out of view: the centring ends where the robot stands"
        centring = replace(centring, ended=why)
    else:
        offset = docking_offset(
            marker.camera_T_marker, align.ca_T_m, align.robot_T_camera, align.trained_T_camera
        )
        stance = offset.inverse()  # the base in the dock frame
        # It keeps the gap it started at (the current-seeking's, where it moved closer) and the
        # heading the marker docks with (the seeking may have turned for a milliamp or two)
        hold = centring.hold or Pose2D(stance.x_m, 0.0, 0.0)
        centring = replace(centring, stance=stance, hold=hold)
    return replace(state, centring=centring), Charge(
        CHARGE, "read the current where the marker puts the coil", True,
        state.context.config.charge_settle_s,
    )  # fmt: skip


def _search_moves(
    state: State, plans: tuple[MovePlan, ...], reason: str
) -> tuple[State, Command | None]:
    """A search's moves: the first now, the rest pending; None when it has none."""
    if not plans:
        return state, None
    first, *rest = plans
    # The charge's wait starts again from the reading after the last move.
    state = replace(state, pending=tuple(rest), charge_start_ns=None)
    return state, Move(CHARGE, reason, first)


def _docked(state: State, obs: ChargerRead, message: str) -> tuple[State, Command]:
    """Docked and charging: done, or hold until charged (--charge-until), or undock."""
    cfg = state.context.config
    until = cfg.charge_until
    if until.battery_share > 0 and obs.battery_share is None:
        return state, Finish(
            CHARGE, "no_battery_reading",
            f"{message}, but the charger reports no battery charge: cannot charge until "
            f"{until.text()} (map [charger] battery to the charger's state-of-charge signal, "
            "or give a time or a charge in Ah)",
        )  # fmt: skip
    if until.any:
        state = replace(
            state, phase=HOLD, phase_start_ns=None, last_read_ns=obs.t_ns,
            hold_start_ns=obs.t_ns if state.hold_start_ns is None else state.hold_start_ns,
        )  # fmt: skip
        why = f"{message}; charge until {until.text()}"
        return state, Charge(HOLD, why, True, cfg.hold_check_s)
    if cfg.undock:
        return _start_undock(state, message)
    return state, Finish(CHARGE, DOCKED, message)


def _hold(state: State, obs: ChargerRead) -> tuple[State, Command]:
    """Charging until the target, watching the current: a drop (the receiver pushed) first
    searches on the current, then re-aligns on the marker (the charge phase's own way, with its
    bounded retries); what was charged before counts on."""
    cfg = state.context.config
    assert state.last_read_ns is not None and state.hold_start_ns is not None
    charged = state.charged_ah + obs.current_a * (obs.t_ns - state.last_read_ns) / 1e9 / 3600
    elapsed_s = (obs.t_ns - state.hold_start_ns) / 1e9
    state = replace(state, charged_ah=charged, last_read_ns=obs.t_ns)
    until = cfg.charge_until
    done = f"charged {charged:.4f} Ah in {elapsed_s:.0f} s"
    if obs.battery_share is not None:
        done += f", battery at {obs.battery_share:.1%}"
    if until.reached(elapsed_s, charged, obs.battery_share):
        if cfg.undock:
            return _start_undock(state, done)
        return state, Finish(HOLD, DOCKED, f"{done} (until {until.text()})")
    if obs.current_a < cfg.min_current_a:
        state = replace(
            state, phase=CHARGE, phase_start_ns=None, seek=None, centring=None, pending=(),
            charge_start_ns=None,
        )  # fmt: skip
        return _charge(state, obs)
    why = f"charging at {obs.current_a:.3f} A: {done}, until {until.text()}"
    return state, Charge(HOLD, why, True, cfg.hold_check_s)


def _start_undock(state: State, why: str) -> tuple[State, Command]:
    state = replace(state, phase=UNDOCK, phase_start_ns=None, charge_start_ns=None)
    return state, Charge(UNDOCK, f"{why}; undock: switch the charger off", False, 0.5)


def _undock(state: State, obs: ChargerRead) -> tuple[State, Command]:
    """The charger must be off (no current) before the robot moves: checked for
    charger_off_s, then back off to the staging distance."""
    cfg = state.context.config
    since = obs.t_ns if state.charge_start_ns is None else state.charge_start_ns
    state = replace(state, charge_start_ns=since)
    if obs.current_a <= OFF_CURRENT_A:
        plan = plan_move(Pose2D(-cfg.staging_m, 0.0, 0.0), allow_reverse=True)
        why = f"charger off ({obs.current_a:.3f} A): back off to the staging distance"
        return state, Move(UNDOCK, why, plan)
    if (obs.t_ns - since) / 1e9 < cfg.charger_off_s:
        return state, Charge(UNDOCK, f"{obs.current_a:.3f} A still flowing: wait", False, 0.5)
    return state, Finish(
        UNDOCK, "charger_not_off",
        f"the current is still {obs.current_a:.3f} A {cfg.charger_off_s:g} s after the charger "
        "was switched off: the robot stays where it is",
    )  # fmt: skip


def _undocked(state: State, obs: Moved) -> tuple[State, Command]:
    staging = state.context.config.staging_m
    return state, Finish(UNDOCK, UNDOCKED, f"undocked: the charger off, {staging:g} m back")


def start_undock(context: Context) -> tuple[State, Command]:
    """The first state and command of an undocking alone (a robot left docked)."""
    return _start_undock(State(context, phase=UNDOCK), "left docked")


def _seek_target_a(cfg: ProcedureConfig) -> float:
    """The current the search goes on to: its share of the peak (the charge counts from
    ``min_current_a``, 90 % of it)."""
    return cfg.min_current_a / 0.9 * cfg.seek.target_share


def _charge_moved(state: State, obs: Moved) -> tuple[State, Command]:
    """A current-seeking move done: the next of its moves, or read the current again."""
    if state.pending:
        first, *rest = state.pending
        return replace(state, pending=tuple(rest)), Move(CHARGE, "current-seeking move", first)
    if state.centring is not None and not state.centring.done:
        return state, Look(CHARGE, "centring: where the coil is now", "marker")
    cfg = state.context.config
    return state, Charge(CHARGE, "read the current after a current-seeking move", True,
                         cfg.charge_settle_s)  # fmt: skip


_HANDLERS: dict[tuple[str, type], Any] = {
    (IDENTIFY, Sighting): _identify,
    (IDENTIFY, Moved): _identify_moved,
    (COIL_SIDE, Moved): _coil_side_moved,
    (COIL_SIDE, Sighting): _coil_side_sighting,
    (MARKER, MarkerSeen): _marker,
    (MARKER, Moved): _marker_moved,
    (ALIGN, MarkerSeen): _align,
    (ALIGN, Moved): _align_moved,
    (CHARGE, ChargerRead): _charge,
    (CHARGE, MarkerSeen): _charge_marker,
    (CHARGE, Moved): _charge_moved,
    (HOLD, ChargerRead): _hold,
    (UNDOCK, ChargerRead): _undock,
    (UNDOCK, Moved): _undocked,
}


# -- helpers -------------------------------------------------------------------------------
def _to_odom(odometry: Pose2D, xy: tuple[float, float]) -> tuple[float, float]:
    p = odometry.compose(Pose2D(xy[0], xy[1], 0.0))
    return p.x_m, p.y_m


def _in_robot(odometry: Pose2D, xy: tuple[float, float]) -> tuple[float, float]:
    p = Pose2D(xy[0], xy[1], 0.0).relative_to(odometry)
    return p.x_m, p.y_m


def _offset_text(offset: Pose2D | None) -> str:
    if offset is None:
        return "unknown"
    return f"{offset.distance_m * 1000:.1f} mm, {math.degrees(offset.theta_rad):+.2f} deg from the dock"
