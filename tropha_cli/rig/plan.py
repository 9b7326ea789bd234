"""Sweep planning: the grid in serpentine order, soft-limit checks before any motion, resume keys."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence

from tropha_cli.errors import InputError
from tropha_cli.geometry.coil_pose import DOF_KEYS, Pose, dof_unit
from tropha_cli.hw.stage_config import StageConfig, check_pose

KEY_DECIMALS = 6  # points are identified by their values rounded to 1e-6 mm / degree


def serpentine(
    lateral_mm: Sequence[float], yaw_deg: Sequence[float], gap_mm: Sequence[float]
) -> list[Pose]:
    """All grid points, lateral fastest, each row reversed from the last (no long return moves)."""
    points: list[Pose] = []
    forward = True
    yaw_forward = True
    for gap in gap_mm:
        yaws = list(yaw_deg) if yaw_forward else list(reversed(yaw_deg))
        for yaw in yaws:
            row = list(lateral_mm) if forward else list(reversed(lateral_mm))
            points += [{"lateral_mm": x, "yaw_deg": yaw, "gap_mm": gap} for x in row]
            forward = not forward
        yaw_forward = not yaw_forward
    return points


def point_key(pose: Pose) -> tuple[float, float, float]:
    """A hashable identity of a grid point."""
    return (
        round(pose["lateral_mm"], KEY_DECIMALS),
        round(pose["yaw_deg"], KEY_DECIMALS),
        round(pose["gap_mm"], KEY_DECIMALS),
    )


def check_plan(stage: StageConfig, points: Iterable[Pose]) -> None:
    """Refuse the whole plan if any point is outside the soft limits (before anything moves)."""
    for i, pose in enumerate(points):
        try:
            check_pose(stage, pose, what=f"grid point {i}")
        except InputError as err:
            raise InputError(
                f"{err.message}; nothing was moved",
                hint=err.hint
                or "narrow --lateral/--yaw/--gap to the limits in [stage.axes] of the rig profile",
            ) from None


def check_resolution(
    grid: Mapping[str, Sequence[float]],
    stop_at: Callable[[str, float], float | None],
    min_grid_step: Callable[[str], float | None],
) -> None:
    """Refuse grid values of one dof that the stage stops at the same place (before any motion).

    grid: dof -> its values. stop_at(dof, value): where a move there stops (a stepper stops on
    whole motor steps; None when unknown); min_grid_step(dof): the step to suggest instead. A
    grid finer than a step (``--yaw 0:1:0.1`` on a rotary axis of 8.889 steps per degree) would
    measure one position twice under two names, and the report would read noise as a trend.
    """
    for dof, values in grid.items():
        first_at: dict[float, float] = {}
        for value in values:
            stop = stop_at(dof, value)
            if stop is None:
                break
            other = first_at.setdefault(round(stop, KEY_DECIMALS), value)
            if other != value:
                unit = dof_unit(dof)
                option = "--" + next(name for name, key in DOF_KEYS.items() if key == dof)
                raise InputError(
                    f"{option}: {other:g} and {value:g} {unit} stop at the same motor step of "
                    f"the stage ({stop:.6g} {unit}), so one position would be measured twice; "
                    "nothing was moved",
                    hint=f"use a {option} step of at least {min_grid_step(dof) or 0:g} {unit} "
                    "(one motor step and the last decimal of a G-code coordinate)",
                )


def remaining(
    points: Sequence[Pose], done: set[tuple[float, float, float]]
) -> list[tuple[int, Pose]]:
    """(index, pose) of the points not measured yet, in plan order."""
    return [(i, p) for i, p in enumerate(points) if point_key(p) not in done]


def travel(points: Sequence[Pose]) -> float:
    """Total path length through the points, summing |delta| per dof (mm + degrees)."""
    total = 0.0
    for a, b in zip(points, points[1:], strict=False):
        total += sum(abs(a[d] - b[d]) for d in a)
    return total
