"""The report figure of a sweep: heatmap with the tolerance contour, 1-D curves through the reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tropha_cli.rig.tolerance import PAPER_LATERAL_MM, PAPER_YAW_DEG, Grid, Tolerance


def write_report_png(grid: Grid, tol: Tolerance, path: Path, title: str = "") -> Path:
    """Draw the heatmap and both curves into one PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")  # files only; never a window
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), gridspec_kw={"width_ratios": [1.5, 1, 1]})
    heat, lat_ax, yaw_ax = axes
    current = np.ma.masked_invalid(grid.current_a)
    mesh = heat.pcolormesh(
        grid.lateral_mm, grid.yaw_deg, current, shading="nearest", cmap="viridis"
    )
    fig.colorbar(mesh, ax=heat, label="receiver current (A)")
    if len(grid.lateral_mm) > 1 and len(grid.yaw_deg) > 1:
        heat.contour(grid.lateral_mm, grid.yaw_deg, np.nan_to_num(grid.current_a), levels=[tol.threshold_a],
                     colors="white", linewidths=1.5)  # fmt: skip
    heat.add_patch(
        Rectangle(
            (tol.peak_lateral_mm - PAPER_LATERAL_MM, tol.peak_yaw_deg - PAPER_YAW_DEG),
            2 * PAPER_LATERAL_MM,
            2 * PAPER_YAW_DEG,
            fill=False,
            edgecolor="red",
            linestyle="--",
            label="paper: 1 cm, 20 deg",
        )  # fmt: skip
    )
    heat.plot([tol.peak_lateral_mm], [tol.peak_yaw_deg], "w*", markersize=10, label="peak")
    heat.set_xlabel("lateral offset (mm)")
    heat.set_ylabel("yaw (deg)")
    heat.set_title(f"current at gap {grid.gap_mm:g} mm; white: {tol.fraction:.0%} of peak")
    heat.legend(loc="lower right", fontsize=8)

    ry = int(np.argmin(np.abs(grid.yaw_deg - tol.peak_yaw_deg)))
    rx = int(np.argmin(np.abs(grid.lateral_mm - tol.peak_lateral_mm)))
    for ax, xs, ys, ref, reach, paper, label in (
        (lat_ax, grid.lateral_mm, grid.current_a[ry, :], tol.peak_lateral_mm, tol.lateral_reach_mm, PAPER_LATERAL_MM,
         f"lateral offset (mm) at yaw {tol.peak_yaw_deg:g} deg"),
        (yaw_ax, grid.yaw_deg, grid.current_a[:, rx], tol.peak_yaw_deg, tol.yaw_reach_deg, PAPER_YAW_DEG,
         f"yaw (deg) at lateral {tol.peak_lateral_mm:g} mm"),
    ):  # fmt: skip
        ax.plot(xs, ys, "o-", markersize=3)
        ax.axhline(
            tol.threshold_a, color="grey", linestyle=":", label=f"{tol.fraction:.0%} of peak"
        )
        ax.axvspan(ref - reach[0], ref + reach[1], color="green", alpha=0.12, label="tolerance")
        ax.axvline(ref - paper, color="red", linestyle="--", linewidth=1)
        ax.axvline(ref + paper, color="red", linestyle="--", linewidth=1, label="paper")
        ax.set_xlabel(label)
        ax.set_ylabel("current (A)")
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=8)
    lat_ax.set_title(f"lateral tolerance {tol.lateral_tolerance_mm:.1f} mm")
    yaw_ax.set_title(f"yaw tolerance {tol.yaw_tolerance_deg:.1f} deg")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
