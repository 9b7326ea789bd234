"""Tolerance analysis of a sweep: peak current, and how far lateral offset and yaw may go.

Pure numpy. The peak current is the highest current measured. The peak, where the tolerances
are measured from, is where it was measured; on a plateau (points within 3 % of the highest
current) it is the plateau point nearest lateral 0, yaw 0, so that noise does not decide it (the
result then gives both places, and the current at each). The tolerance along one degree of
freedom is the largest misalignment from the peak
that keeps the current at or above ``fraction`` of the peak current on the straight line
through the peak, with the crossing interpolated linearly between grid points; the smaller of
the two sides counts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

PAPER_LATERAL_MM = 10.0  # paper, Appendix: the coil module needs about 1 cm position accuracy
PAPER_YAW_DEG = 20.0  # paper, Appendix: ... and 20 degrees angle accuracy
DEFAULT_FRACTION = 0.9
PLATEAU_SHARE = 0.97  # within 3 % of the highest current: the plateau (noise there is ~1 %)


@dataclass(frozen=True)
class Grid:
    """Current on a lateral x yaw grid at one gap; NaN where not measured."""

    lateral_mm: NDArray[np.float64]  # (X,)
    yaw_deg: NDArray[np.float64]  # (Y,)
    current_a: NDArray[np.float64]  # (Y, X)
    gap_mm: float


def to_grid(rows: Sequence[tuple[float, float, float, float]], gap_mm: float | None = None) -> Grid:
    """Arrange (lateral, yaw, gap, current) rows at one gap (default: the most measured gap)."""
    if not rows:
        raise ValueError("no points")
    gaps = [r[2] for r in rows]
    if gap_mm is None:
        gap_mm = max(set(gaps), key=gaps.count)
    picked = [r for r in rows if abs(r[2] - gap_mm) < 1e-9]
    if not picked:
        raise ValueError(f"no points at gap {gap_mm:g} mm")
    xs = np.array(sorted({r[0] for r in picked}))
    ys = np.array(sorted({r[1] for r in picked}))
    grid = np.full((len(ys), len(xs)), np.nan)
    for x, y, _, current in picked:
        grid[np.searchsorted(ys, y), np.searchsorted(xs, x)] = current
    return Grid(xs, ys, grid, float(gap_mm))


def _side_reach(
    offsets: NDArray[np.float64], values: NDArray[np.float64], threshold: float
) -> float:
    """How far from offset 0 (the first entry) the values stay >= threshold, interpolated."""
    reach = 0.0
    for i in range(1, len(offsets)):
        prev, cur = values[i - 1], values[i]
        if math.isnan(cur):
            return reach
        if cur < threshold:
            t = (prev - threshold) / (prev - cur) if prev != cur else 0.0
            return reach + t * (offsets[i] - offsets[i - 1])
        reach = offsets[i]
    return reach  # above threshold to the edge of the grid: a lower bound


def line_tolerance(
    axis: NDArray[np.float64], values: NDArray[np.float64], ref: float, threshold: float
) -> tuple[float, float]:
    """(reach on the negative side, reach on the positive side) from ``ref`` along one line."""
    i0 = int(np.argmin(np.abs(axis - ref)))
    if math.isnan(values[i0]) or values[i0] < threshold:
        return 0.0, 0.0
    pos = _side_reach(axis[i0:] - axis[i0], values[i0:], threshold)
    neg = _side_reach(axis[i0] - axis[i0::-1], values[i0::-1], threshold)
    return float(neg), float(pos)


@dataclass(frozen=True)
class Tolerance:
    """The result of the analysis (JSON-ready through ``as_dict``)."""

    peak_current_a: float  # the highest current measured (the threshold is a fraction of it)
    # The peak: where the tolerances are measured from (the plateau point nearest the origin,
    # see the module's docstring), and the current measured there.
    peak_lateral_mm: float
    peak_yaw_deg: float
    peak_point_current_a: float
    # Where the highest current was measured (on a plateau, where noise put it).
    highest_lateral_mm: float
    highest_yaw_deg: float
    fraction: float
    threshold_a: float
    lateral_reach_mm: tuple[float, float]
    yaw_reach_deg: tuple[float, float]
    # The paper box (|lateral| <= 10 mm, |yaw| <= 20 deg around the peak) all above threshold;
    # None when no measured point in it is below threshold but the grid does not cover it.
    box_ok: bool | None
    gap_mm: float
    points: int
    edge_limited: (
        bool  # a reach ended at the edge of the grid (or the peak is on it): a lower bound
    )
    # Per axis, whether its smaller side's reach ended at the grid's edge (a lower bound).
    lateral_edge_limited: bool
    yaw_edge_limited: bool

    @property
    def lateral_tolerance_mm(self) -> float:
        """The smaller side's reach in lateral offset."""
        return min(self.lateral_reach_mm)

    @property
    def yaw_tolerance_deg(self) -> float:
        """The smaller side's reach in yaw."""
        return min(self.yaw_reach_deg)

    def as_dict(self) -> dict[str, object]:
        """A JSON-ready dict."""
        return {
            "peak_current_a": self.peak_current_a,
            "peak_at": {
                "lateral_mm": self.peak_lateral_mm,
                "yaw_deg": self.peak_yaw_deg,
                "gap_mm": self.gap_mm,
                "current_a": self.peak_point_current_a,
            },
            "highest_at": {
                "lateral_mm": self.highest_lateral_mm,
                "yaw_deg": self.highest_yaw_deg,
                "gap_mm": self.gap_mm,
            },
            "fraction": self.fraction,
            "threshold_a": self.threshold_a,
            "lateral_tolerance_mm": self.lateral_tolerance_mm,
            "yaw_tolerance_deg": self.yaw_tolerance_deg,
            "lateral_reach_mm": {
                "negative": self.lateral_reach_mm[0],
                "positive": self.lateral_reach_mm[1],
            },
            "yaw_reach_deg": {"negative": self.yaw_reach_deg[0], "positive": self.yaw_reach_deg[1]},
            "edge_limited": self.edge_limited,
            "paper": {
                "lateral_mm": PAPER_LATERAL_MM,
                "yaw_deg": PAPER_YAW_DEG,
                "lateral_ok": _verdict(
                    self.lateral_tolerance_mm >= PAPER_LATERAL_MM, self.lateral_edge_limited
                ),
                "yaw_ok": _verdict(self.yaw_tolerance_deg >= PAPER_YAW_DEG, self.yaw_edge_limited),
                "box_ok": self.box_ok,
            },
            "gap_mm": self.gap_mm,
            "points": self.points,
        }


def analyse(grid: Grid, fraction: float = DEFAULT_FRACTION) -> Tolerance:
    """Peak, threshold and tolerances of a grid."""
    if not 0.0 < fraction <= 1.0:
        raise ValueError("fraction must be in (0, 1]")
    current = grid.current_a
    if np.all(np.isnan(current)):
        raise ValueError("no measured current")
    peak = float(np.nanmax(current))
    threshold = fraction * peak
    ry, rx = _peak_index(grid, peak)
    # Where the highest current was measured: the peak itself when it measured that much (the
    # charger's readings are quantised, so several points often tie at the highest).
    hy, hx = (
        (ry, rx)
        if current[ry, rx] == peak
        else np.unravel_index(int(np.nanargmax(current)), current.shape)
    )
    ref_x, ref_y = float(grid.lateral_mm[rx]), float(grid.yaw_deg[ry])
    lat = line_tolerance(grid.lateral_mm, current[ry, :], ref_x, threshold)
    yaw = line_tolerance(grid.yaw_deg, current[:, rx], ref_y, threshold)
    span_x = (ref_x - grid.lateral_mm[0], grid.lateral_mm[-1] - ref_x)
    span_y = (ref_y - grid.yaw_deg[0], grid.yaw_deg[-1] - ref_y)
    edge = any(math.isclose(r, s) for r, s in zip(lat + yaw, span_x + span_y, strict=True))
    lat_edge = math.isclose(min(lat), span_x[int(np.argmin(lat))])
    yaw_edge = math.isclose(min(yaw), span_y[int(np.argmin(yaw))])
    in_box = (np.abs(grid.lateral_mm - ref_x) <= PAPER_LATERAL_MM + 1e-9)[None, :] & (
        np.abs(grid.yaw_deg - ref_y) <= PAPER_YAW_DEG + 1e-9
    )[:, None]
    box_values = current[in_box]
    covered = min(span_x) >= PAPER_LATERAL_MM - 1e-9 and min(span_y) >= PAPER_YAW_DEG - 1e-9
    box_ok: bool | None = None  # unknown: nothing in it fails, but the grid does not cover it
    if bool(np.any(box_values < threshold)):
        box_ok = False
    elif covered:
        box_ok = bool(np.all(box_values >= threshold))  # a point not measured (NaN) fails it
    return Tolerance(
        peak_current_a=peak,
        peak_lateral_mm=ref_x,
        peak_yaw_deg=ref_y,
        peak_point_current_a=float(current[ry, rx]),
        highest_lateral_mm=float(grid.lateral_mm[hx]),
        highest_yaw_deg=float(grid.yaw_deg[hy]),
        fraction=fraction,
        threshold_a=threshold,
        lateral_reach_mm=lat,
        yaw_reach_deg=yaw,
        box_ok=box_ok,
        gap_mm=grid.gap_mm,
        points=int(np.sum(~np.isnan(current))),
        edge_limited=edge,
        lateral_edge_limited=lat_edge,
        yaw_edge_limited=yaw_edge,
    )


def _verdict(met: bool, lower_bound: bool) -> bool | None:
    """Whether a paper figure is met: True, False, or None when the tolerance found is only a
    lower bound (the grid ended first) below it."""
    if met:
        return True
    return None if lower_bound else False


def _peak_index(grid: Grid, peak: float) -> tuple[int, int]:
    """(yaw index, lateral index) of the plateau point nearest lateral 0, yaw 0 (in grid steps)."""
    ys, xs = np.nonzero(np.nan_to_num(grid.current_a, nan=-np.inf) >= PLATEAU_SHARE * peak)
    step_x = float(np.min(np.diff(grid.lateral_mm))) if len(grid.lateral_mm) > 1 else 1.0
    step_y = float(np.min(np.diff(grid.yaw_deg))) if len(grid.yaw_deg) > 1 else 1.0
    dist = np.hypot(grid.lateral_mm[xs] / step_x, grid.yaw_deg[ys] / step_y)
    best = int(np.argmin(dist))
    return int(ys[best]), int(xs[best])
