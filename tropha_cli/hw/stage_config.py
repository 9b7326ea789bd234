"""The stage's configuration: a rig profile's ``[stage]`` table, for the GRBL stage driver.

How each degree of freedom of the coil pair (lateral offset, yaw, gap) maps onto a controller
axis, the soft limits, the timeouts and the park pose. Read here, where the driver
(``tropha_cli.hw.grbl``) lives; a rig profile (``tropha_cli.rig.profile``) holds one.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from tropha_cli.config import Table
from tropha_cli.errors import InputError
from tropha_cli.geometry.coil_pose import DOF_KEYS, DOFS, Pose, dof_unit

GRBL_AXES = ("X", "Y", "Z")  # Grbl 1.1 has three axes (interface.md)


@dataclass(frozen=True)
class AxisMap:
    """How one degree of freedom maps onto a controller axis: machine = origin + scale * value."""

    dof: str
    axis: str
    origin: float  # machine coordinate (controller units) where the dof is zero
    scale: float  # controller units per dof unit (mm per mm, or "mm" per degree on a rotary)
    min: float
    max: float
    feed_per_min: float  # controller units per minute for this axis' moves

    def to_machine(self, value: float) -> float:
        """Machine coordinate of a dof value."""
        return self.origin + self.scale * value

    def from_machine(self, machine: float) -> float:
        """Dof value of a machine coordinate."""
        return (machine - self.origin) / self.scale

    def unit(self) -> str:
        """``mm`` or ``deg``, from the dof name."""
        return dof_unit(self.dof)


@dataclass(frozen=True)
class StageConfig:
    """The motorised stage: a GRBL 1.1 controller on a serial port."""

    port: str
    baud: int
    axes: dict[str, AxisMap]  # dof -> mapping; dofs without an axis are fixed
    homing: bool
    settle_ms: float
    status_poll_hz: float
    connect_timeout_s: float
    move_timeout_s: float
    home_timeout_s: float
    park: Pose  # where the stage goes after a run or on Ctrl-C ({} = stay)
    fixed: Pose  # values of dofs that no axis moves (e.g. a gap set by hand)


def parse_stage(t: Table) -> StageConfig:
    port = t.get("port", str)
    baud = t.integer("baud", 115200, minimum=1)
    homing = t.get("homing", bool)
    settle_ms = t.positive("settle_ms", 200.0, allow_zero=True)
    poll_hz = t.positive("status_poll_hz", 10.0)  # Grbl asks for <= 5..10 Hz on AVR boards
    connect_s = t.positive("connect_timeout_s", 5.0)
    move_s = t.positive("move_timeout_s", 60.0)
    home_s = t.positive("home_timeout_s", 120.0)
    default_feed = t.positive("feed_per_min", 1000.0)
    axes_t = t.table("axes")
    axes: dict[str, AxisMap] = {}
    used_letters: dict[str, str] = {}
    for key in axes_t.keys():
        if key not in DOF_KEYS:  # let done() report it, with the known names as the hint
            axes_t.used.update(DOF_KEYS)
            axes_t.done()
        a = axes_t.table(key)
        dof = DOF_KEYS[key]
        letter = a.get("axis", str).upper()
        if letter not in GRBL_AXES:
            raise a.error(
                "axis",
                f"field '{a.field('axis')}' is {letter!r}; GRBL 1.1 has axes X, Y, Z",
                hint="map the rotary stage onto one of X, Y, Z (its units are then degrees)",
            )
        if letter in used_letters:
            raise a.error(
                "axis",
                f"field '{a.field('axis')}' uses {letter}, already used by {used_letters[letter]}",
            )
        used_letters[letter] = key
        scale = a.number("scale", 1.0)
        if scale == 0:
            raise a.error("scale", f"field '{a.field('scale')}' must not be zero")
        lo, hi = a.number("min"), a.number("max")
        if lo > hi:
            raise a.error("min", f"field '{a.field('min')}' ({lo}) is above max ({hi})")
        feed = a.positive("feed_per_min", default_feed)
        axes[dof] = AxisMap(dof, letter, a.number("origin"), scale, lo, hi, feed)
        a.done()
    if not axes:
        raise axes_t.error(None, "[stage.axes] maps no degree of freedom")
    fixed_t = t.table("fixed", default={})
    fixed = _pose_table(fixed_t)
    for dof in fixed:
        if dof in axes:
            key = dof.split("_")[0]
            raise fixed_t.error(key, f"field '{fixed_t.field(key)}' is moved by an axis")
    park_t = t.table("park", default={})
    park = _pose_table(park_t)
    t.done()
    cfg = StageConfig(
        port, baud, axes, homing, settle_ms, poll_hz, connect_s, move_s, home_s, park, fixed
    )
    for dof, value in park.items():
        axis = axes.get(dof)
        if axis is not None and not axis.min - 1e-9 <= value <= axis.max + 1e-9:
            key = dof.split("_")[0]
            raise park_t.error(
                key,
                f"field '{park_t.field(key)}' = {value:g} {axis.unit()} is outside the soft limits "
                f"{axis.min:g} .. {axis.max:g}",
            )
    return cfg


def _pose_table(t: Table) -> Pose:
    pose: Pose = {}
    for key in t.keys():
        if key not in DOF_KEYS:
            t.used.update(DOF_KEYS)
            t.done()
        pose[DOF_KEYS[key]] = t.number(key)
    t.done()
    return pose


def _check_in_range(axis: AxisMap, value: float, what: str) -> None:
    if not axis.min - 1e-9 <= value <= axis.max + 1e-9:
        raise InputError(
            f"{what} = {value:g} {axis.unit()} is outside the soft limits {axis.min:g} .. {axis.max:g}",
        )


def check_pose(stage: StageConfig, pose: Mapping[str, float], what: str = "target") -> None:
    """Raise InputError if a pose asks for a dof outside its soft limits or one no axis moves."""
    for dof, value in pose.items():
        if dof not in DOFS:
            raise InputError(f"{what}: unknown degree of freedom {dof!r}")
        axis = stage.axes.get(dof)
        if axis is None:
            fixed = stage.fixed.get(dof)
            if fixed is not None and abs(fixed - value) < 1e-9:
                continue
            raise InputError(
                f"{what}: {dof} = {value:g} but no stage axis moves {dof.split('_')[0]}",
                hint=f"map it under [stage.axes.{dof.split('_')[0]}] in the rig profile, or leave the option out",
            )
        _check_in_range(axis, value, f"{what} {dof}")
