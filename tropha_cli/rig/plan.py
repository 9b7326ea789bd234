"""Sweep planning: the grid in serpentine order, soft-limit checks before any motion, resume keys."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from tropha_cli.errors import InputError
from tropha_cli.rig.profile import Pose, StageConfig, check_pose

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
