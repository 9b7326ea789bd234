"""The alignment step: one iteration of coil alignment, a pure step function.

``step(state, observation) -> (state, command)``: the observation is the marker pose in the
latest image; the command is a rotate / go-straight / rotate move, ``Done`` once the measured
offset is within tolerance, or ``Fail``. It is the ``align`` phase of the docking procedure
(``tropha_cli.dock.procedure.machine``), which the simulated world, replays and a live robot all run;
``correction_plan`` is also the plan ``tropha dock offset`` prints (docs/design.md, "Motion").
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, field, replace

import numpy as np

from tropha_cli.dock.procedure.reference import DockReference
from tropha_cli.geometry.docking import CameraMount, docking_offset
from tropha_cli.geometry.motion import MovePlan, plan_move
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.vision.marker import MarkerPose

# Aligned when the measured offset is within these (issue 3, section 4: 2 mm and 1 deg; far
# tighter than the coil module needs, about 1 cm and 20 deg, paper appendix).
POSITION_TOL_M = 0.002
HEADING_TOL_RAD = math.radians(1.0)
# While moves are left, keep correcting until within this fraction of the tolerance, so that
# measurement noise near the dock does not stop the loop just inside the limit.
AIM_FRACTION = 0.5
# A move straight to the dock may turn at most this much in total; otherwise the robot first
# goes to a staging pose on the docking axis, STAGING_DISTANCE_M behind the dock, so that the
# final approach is nearly straight. Why: a small sideways correction done directly means two
# turns of up to 90 deg, and turn errors grow with the angle turned; from the staging pose
# the same correction needs turns of a few degrees.
MAX_DIRECT_TURN_RAD = math.radians(30.0)
STAGING_DISTANCE_M = 0.06
# Moves allowed before giving up (issue 3: within tolerance in at most 3 iterations).
MAX_MOVES = 3


@dataclass(frozen=True)
class DockConfig:
    """Tolerances and limits of the alignment loop."""

    position_tol_m: float = POSITION_TOL_M
    heading_tol_rad: float = HEADING_TOL_RAD
    aim_fraction: float = AIM_FRACTION
    max_direct_turn_rad: float = MAX_DIRECT_TURN_RAD
    staging_distance_m: float = STAGING_DISTANCE_M
    max_moves: int = MAX_MOVES
    # Driving backwards keeps turns small, and turns are what dead reckoning gets wrong.
    allow_reverse: bool = True


@dataclass(frozen=True)
class DockState:
    """The alignment loop's context (trained marker pose, mount) and progress.

    ca_T_m: (4, 4) the marker seen from the docking position. robot_T_camera: (4, 4) RB_T_CB.
    trained_T_camera: (4, 4) RA_T_CA, the mount the reference was trained with, when the mount
    was calibrated again since (geometry/docking.py); None: the same mount.
    """

    ca_T_m: np.ndarray
    robot_T_camera: np.ndarray
    config: DockConfig = DockConfig()
    moves: int = 0
    offsets: tuple[Pose2D, ...] = field(default=())
    trained_T_camera: np.ndarray | None = None

    @classmethod
    def from_reference(
        cls, ref: DockReference, config: DockConfig | None = None, mount: CameraMount | None = None
    ) -> DockState:
        """The start state of a docking run with a trained dock reference; ``mount``: the
        camera mount now, when it differs from the one the reference was trained with."""
        if mount is None or _same_mount(mount, ref.mount):
            return cls(ref.ca_T_m, ref.mount.robot_T_camera(), config or DockConfig())
        return cls(
            ref.ca_T_m, mount.robot_T_camera(), config or DockConfig(),
            trained_T_camera=ref.mount.robot_T_camera(),
        )  # fmt: skip


def _same_mount(a: CameraMount, b: CameraMount) -> bool:
    """Equal to 1 nm / 1 nrad: a mount written to a file and read back is the same mount."""
    return all(
        math.isclose(x, y, rel_tol=0.0, abs_tol=1e-9)
        for x, y in zip(astuple(a), astuple(b), strict=True)
    )


@dataclass(frozen=True)
class Move:
    """Execute this plan, then observe again."""

    plan: MovePlan
    offset: Pose2D


@dataclass(frozen=True)
class Done:
    """The measured offset is within tolerance: the coils are aligned."""

    offset: Pose2D


@dataclass(frozen=True)
class Fail:
    """Alignment cannot continue; ``reason`` says why for the user."""

    reason: str
    offset: Pose2D | None = None


Command = Move | Done | Fail


def within_tolerance(offset: Pose2D, config: DockConfig, fraction: float = 1.0) -> bool:
    """Whether a docking offset is within ``fraction`` of the tolerances."""
    return (
        offset.distance_m <= fraction * config.position_tol_m
        and abs(offset.theta_rad) <= fraction * config.heading_tol_rad
    )


def correction_plan(offset: Pose2D, config: DockConfig, last_move: bool = False) -> MovePlan:
    """The next move towards the docking pose ``offset`` (in the current robot frame).

    A pure turn when the position is already within tolerance; straight to the dock when that
    needs little turning or no move would be left after staging; otherwise to the staging pose
    behind the dock (see MAX_DIRECT_TURN_RAD).
    """
    if offset.distance_m <= config.position_tol_m:
        # Driving a millimetre sideways means two large turns, whose errors cost more heading
        # than the millimetre is worth: keep the position, fix the heading.
        return MovePlan(0.0, 0.0, offset.theta_rad)
    direct = plan_move(offset, allow_reverse=config.allow_reverse)
    if last_move or direct.total_turn_rad <= config.max_direct_turn_rad:
        return direct
    staging = offset.compose(Pose2D(-config.staging_distance_m, 0.0, 0.0))
    return plan_move(staging, allow_reverse=config.allow_reverse)


def step(state: DockState, observation: MarkerPose) -> tuple[DockState, Command]:
    """Take the marker pose seen now, return the next state and what the base should do."""
    if not observation.found or observation.camera_T_marker is None:
        return state, Fail("the marker is not in view")
    offset = docking_offset(
        observation.camera_T_marker, state.ca_T_m, state.robot_T_camera, state.trained_T_camera
    )
    state = replace(state, offsets=(*state.offsets, offset))
    moves_left = state.moves < state.config.max_moves
    fraction = state.config.aim_fraction if moves_left else 1.0
    if within_tolerance(offset, state.config, fraction):
        return state, Done(offset)
    if not moves_left:
        return state, Fail(
            f"not aligned after {state.moves} moves: {offset.distance_m * 1000:.1f} mm, "
            f"{math.degrees(offset.theta_rad):.2f} deg off",
            offset,
        )
    last_move = state.moves + 1 >= state.config.max_moves
    plan = correction_plan(offset, state.config, last_move)
    return replace(state, moves=state.moves + 1), Move(plan, offset)
