"""Pictures of docking runs: one run seen from above, and many runs' final coil offsets.

matplotlib's object API (no global backend switch), written through ``atomic_write``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tropha_cli.atomic import atomic_write
from tropha_cli.geometry.transforms import Pose2D

if TYPE_CHECKING:
    from tropha_cli.dock.run.outcome import DockOutcome


def _figure(width_in: float, height_in: float) -> Any:
    from matplotlib.figure import Figure

    return Figure(figsize=(width_in, height_in), dpi=100, layout="constrained")


def _save(fig: Any, path: Path) -> Path:
    with atomic_write(Path(path), "wb", what="picture") as handle:
        fig.savefig(handle, format="png")
    return Path(path)


def _save_floor(fig: Any, ax: Any, path: Path) -> Path:
    """Finish a top-down picture of the floor (metres, equal axes) and write it."""
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def _box(ax: Any, pose: Pose2D, length_m: float, width_m: float, **style: Any) -> None:
    c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
    corners = np.array(
        [[length_m / 2, width_m / 2], [-length_m / 2, width_m / 2], [-length_m / 2, -width_m / 2],
         [length_m / 2, -width_m / 2], [length_m / 2, width_m / 2]]
    )  # fmt: skip
    rot = np.array([[c, -s], [s, c]])
    pts = corners @ rot.T + [pose.x_m, pose.y_m]
    ax.plot(pts[:, 0], pts[:, 1], **style)


def write_run_png(outcome: DockOutcome, path: Path, title: str = "") -> Path:
    """One simulated run from above: receiver and coil side, the path, views, the final offset."""
    from tropha_cli.sim.world import docking_world as w

    world, estimates, m = outcome.world, outcome.estimates, outcome.misalignment
    assert world is not None and m is not None, "a picture of a run needs its simulated world"

    fig = _figure(7.5, 7.0)
    ax = fig.add_subplot()
    receiver = world.receiver
    length, width, _ = receiver.model.size_m
    _box(ax, world.receiver_pose, length, width, color="0.2", lw=2)
    cx, cy = receiver.coil_xy_m
    coil = world.receiver_pose.compose(Pose2D(cx, cy, 0.0))
    nx, ny = receiver.coil_normal
    n_world = Pose2D(0, 0, world.receiver_pose.theta_rad).compose(Pose2D(nx, ny, 0.0))
    ax.annotate(
        "coil side", (coil.x_m, coil.y_m), (coil.x_m + 0.25 * n_world.x_m, coil.y_m + 0.25 * n_world.y_m),
        arrowprops={"arrowstyle": "<-", "color": "tab:red"}, color="tab:red", ha="center",
    )  # fmt: skip
    poses = [p for _, _, p in world.history]
    xs, ys = [p.x_m for p in poses], [p.y_m for p in poses]
    ax.plot(xs, ys, "-", color="tab:blue", lw=1, label="transmitter path (true)")
    looks = [p for _, kind, p in world.history if kind == "look"]
    ax.plot(
        [p.x_m for p in looks], [p.y_m for p in looks], "o", color="tab:orange", ms=4, label="views"
    )
    for pose, est in zip(looks, estimates, strict=False):
        ax.annotate(
            f"{est.robot}/{est.view_deg:.0f}\u00b0 DoB {est.degree_of_belief:.1f}",
            (pose.x_m, pose.y_m), fontsize=7, xytext=(4, 4), textcoords="offset points",
        )  # fmt: skip
    start = world.history[0][2]
    ax.plot([start.x_m], [start.y_m], "s", color="tab:green", label="start")
    end = world.transmitter_pose
    _box(ax, end, 2 * w.BASE_RADIUS_M, 2 * w.BASE_RADIUS_M, color="tab:blue", lw=1, ls="--")
    ax.set_title(
        title
        or f"{outcome.receiver}: {outcome.code}; coils {m.lateral_m * 1000:+.1f} mm, "
        f"{math.degrees(m.yaw_rad):+.2f} deg, gap {m.gap_m * 1000:.1f} mm, {outcome.current_a:.3f} A"
    )
    return _save_floor(fig, ax, path)


def write_trials_png(results: Sequence[DockOutcome], config: Any, path: Path) -> Path:
    """Final true coil offsets of many runs against the alignment tolerance."""
    fig = _figure(7.0, 5.0)
    ax = fig.add_subplot()
    docked = [r.misalignment for r in results if r.docked and r.misalignment is not None]
    lat = [m.lateral_m * 1000 for m in docked]
    yaw = [math.degrees(m.yaw_rad) for m in docked]
    ax.plot(lat, yaw, ".", color="tab:blue", label=f"docked ({len(docked)} of {len(results)})")
    tol_mm = config.alignment.position_tol_m * 1000
    tol_deg = math.degrees(config.alignment.heading_tol_rad)
    from matplotlib.patches import Rectangle

    ax.add_patch(
        Rectangle(
            (-tol_mm, -tol_deg), 2 * tol_mm, 2 * tol_deg, fill=False, ls="--", color="tab:red",
            label=f"alignment tolerance {tol_mm:g} mm, {tol_deg:g} deg",
        )
    )  # fmt: skip
    ax.set_xlabel("lateral coil offset (mm, true)")
    ax.set_ylabel("yaw (deg, true)")
    ax.set_title("final coil misalignment")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def write_log_png(log_path: Path, path: Path) -> Path:
    """A logged run from above: the path (true in simulated runs, else odometry), the views with
    their estimates, the moves, and how it ended (``tropha dock --replay LOG --plot``)."""
    from tropha_cli.dock.run.dock_log import TRUTH_RX_TOPIC, TRUTH_TX_TOPIC, read_dock_log
    from tropha_cli.logs import messages
    from tropha_cli.logs.mcap_log import LogReader

    log = read_dock_log(log_path)
    truth_tx: list[Pose2D] = []
    receiver: Pose2D | None = None
    with LogReader(log_path) as reader:
        names = {t.name for t in reader.topics()}
        if TRUTH_TX_TOPIC in names:
            for m in reader.messages([TRUTH_TX_TOPIC, TRUTH_RX_TOPIC]):
                pose = messages.pose2d_from_pose(m.message.pose)
                if m.topic == TRUTH_TX_TOPIC:
                    truth_tx.append(pose)
                else:
                    receiver = pose
    views, labels, odometry = [], [], []
    for step in log.steps:
        obs = step.observation or {}
        if "odometry" in obs:
            odometry.append(Pose2D(*obs["odometry"]))
            if obs.get("observation") == "Sighting":
                views.append(odometry[-1])
    for step in log.steps:
        reason = step.command.get("reason", "")
        if step.command.get("phase") == "identify" and "deg" in reason:
            labels.append(reason.split(":", 1)[-1].strip())
    fig = _figure(7.5, 7.0)
    ax = fig.add_subplot()
    if truth_tx:
        ax.plot([p.x_m for p in truth_tx], [p.y_m for p in truth_tx], "-", color="tab:blue",
                lw=1, label="transmitter path (true)")  # fmt: skip
        start = truth_tx[0]
        # Odometry starts at the true start pose: views drawn in the world frame.
        views = [start.compose(v) for v in views]
    else:
        ax.plot([p.x_m for p in odometry], [p.y_m for p in odometry], "-", color="tab:blue",
                lw=1, label="transmitter path (odometry)")  # fmt: skip
    ax.plot(
        [p.x_m for p in views], [p.y_m for p in views], "o", color="tab:orange", ms=4, label="views"
    )
    for pose, text in zip(views, labels, strict=False):
        ax.annotate(
            text[:40], (pose.x_m, pose.y_m), fontsize=7, xytext=(4, 4), textcoords="offset points"
        )
    if receiver is not None:
        ax.plot([receiver.x_m], [receiver.y_m], "s", color="0.2", ms=10, label="receiver (true)")
    end = log.steps[-1].command if log.steps else {}
    ax.set_title(
        f"{Path(log_path).name}: {end.get('code', 'incomplete')}: {end.get('reason', '')[:70]}"
    )
    return _save_floor(fig, ax, path)


def write_bag_png(report: dict[str, Any], path: Path) -> Path:
    """A bag tropha did not write, frame by frame (``tropha dock --replay BAG --plot``): each
    frame's type and its degree of belief (fused, where the bag has odometry), and the
    continuous viewpoint, per frame and fused."""
    rows = report["estimates"]
    fig = _figure(8.0, 6.0)
    top, bottom = fig.subplots(2, 1, sharex=True)
    robots = sorted({r["robot"] for r in rows})
    colours = {name: f"C{i % 10}" for i, name in enumerate(robots)}
    for name in robots:
        mine = [r for r in rows if r["robot"] == name]
        top.plot([r["t_s"] for r in mine], [r["degree_of_belief"] or 0.0 for r in mine], "o",
                 color=colours[name], mfc="none", label=f"{name} (one frame)")  # fmt: skip
        fused = [r for r in mine if "fused" in r and r["fused"]["robot"] == name]
        if fused:
            top.plot([r["t_s"] for r in fused], [r["fused"]["degree_of_belief"] or 0.0 for r in fused],
                     "s-", color=colours[name], label=f"{name} (fused)")  # fmt: skip
    top.axhline(1.8, ls="--", color="0.5", lw=1, label="threshold 1.8")
    top.set_ylabel("degree of belief")
    top.legend(loc="best", fontsize=7)
    top.grid(True, alpha=0.3)
    bottom.plot([r["t_s"] for r in rows], [r["view_est_deg"] for r in rows], "o", color="tab:blue",
                mfc="none", label="one frame")  # fmt: skip
    fused_rows = [r for r in rows if "fused" in r]
    if fused_rows:
        bottom.plot([r["t_s"] for r in fused_rows], [r["fused"]["view_est_deg"] for r in fused_rows],
                    "s-", color="tab:orange", label="fused")  # fmt: skip
    bottom.set_ylabel("viewpoint (deg)")
    bottom.set_xlabel("log time (s)")
    bottom.set_ylim(0, 360)
    bottom.legend(loc="best", fontsize=7)
    bottom.grid(True, alpha=0.3)
    result = report.get("fused")
    verdict = (
        "no odometry: frames not fused"
        if result is None
        else f"accepted {result['robot']} at {result['accepted_at_s']:.1f} s"
        if result["accepted"]
        else "not accepted"
    )
    top.set_title(f"{Path(report['log']).name}: {report['image_topic']}; {verdict}")
    return _save(fig, path)
