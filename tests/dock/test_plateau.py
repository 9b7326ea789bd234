"""Centring on the current's plateau: the pure search against a charger that limits its current,
and the procedure centring a trial whose camera mount is off sideways (the current alone reads
the same there)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
from cli_runner import run_main

from tropha_cli.dock.procedure import plateau as pl
from tropha_cli.dock.procedure.machine import ProcedureConfig

ON = pl.PlateauConfig(on=True)
LIMIT_A = 0.5


def _current(sideways_m: float, centre_m: float, half_width_m: float) -> float:
    """A current-limited charger: the limit within ``half_width_m`` of the centre, then falling
    by 0.07 A per mm (the simulated pair's edge at the 5 mm gap)."""
    past_mm = (abs(sideways_m - centre_m) - half_width_m) * 1000
    return LIMIT_A if past_mm <= 0 else max(0.0, LIMIT_A - 0.07 * past_mm)


def _centre(
    centre_m: float, half_width_m: float, cfg: pl.PlateauConfig = ON, origin_m=0.004,
    min_move_m=0.0,
):  # fmt: skip
    """Run the centring, the coil going where it is told (not at all for a move shorter than
    ``min_move_m``), from ``origin_m`` sideways (where the marker puts it); where it ended,
    every position it read at, and its last step."""
    t = 0
    at = origin_m
    p = pl.start(_current(at, centre_m, half_width_m), t, at)
    read_at = [at]
    for _ in range(100):
        decided = pl.step(p, _current(at, centre_m, half_width_m), at, t, cfg, cfg.time_s)
        p = decided.plateau
        t += 2_000_000_000
        if p.ended:
            return p, read_at, decided
        assert decided.to_m is not None
        at = decided.to_m if abs(decided.to_m - at) >= min_move_m else at
        read_at.append(at)
    raise AssertionError("the centring did not end")


@pytest.mark.parametrize(
    ("centre_mm", "half_width_mm"),
    [(0.0, 11.0), (9.0, 11.0), (-10.3, 11.0), (4.2, 13.5), (-3.7, 8.0)],
)
def test_it_ends_halfway_between_the_edges(centre_mm: float, half_width_mm: float) -> None:
    p, read_at, _ = _centre(centre_mm / 1000, half_width_mm / 1000)
    assert "centred at" in p.ended and p.goal_m is not None
    # Each edge is known within half the bracket (edge_mm / 2), so the middle is too
    assert abs(p.goal_m - centre_mm / 1000) * 1000 <= ON.edge_mm / 2 + 1e-9
    assert read_at[-1] == p.goal_m  # its last reading was there
    assert p.probes <= ON.probes + 1
    assert all(abs(a - read_at[0]) * 1000 <= ON.range_mm + 1e-9 for a in read_at)


def test_a_base_that_cannot_make_the_smallest_moves_takes_the_bracket_as_it_is() -> None:
    """A base that does not move at all for less than 1.1 mm (a real base's slowest speed):
    the brackets cannot be halved to 1 mm, and are taken at twice that, so the centring still
    ends halfway between the edges, within a bracket's width."""
    p, _, _ = _centre(0.0031, 0.011, min_move_m=0.0011)
    assert "centred at" in p.ended and p.goal_m is not None
    assert abs(p.goal_m - 0.0031) * 1000 <= ON.edge_mm + 1e-9


def test_where_the_coil_did_not_get_to_its_end_it_moves_there_again() -> None:
    p = pl.Plateau(0, LIMIT_A, 0.0, goal_m=0.003, why="centred")
    once = pl.step(p, LIMIT_A, 0.0022, 0, ON, ON.time_s)  # 0.8 mm short
    assert once.to_m == 0.003 and not once.plateau.ended
    done = pl.step(once.plateau, LIMIT_A, 0.0028, 0, ON, ON.time_s)
    assert done.to_m is None and done.plateau.ended == "centred (-0.2 mm from it)"
    # Twice moved again and still short: it ends there all the same (its probes are bounded)
    p = replace(p, goal_tries=2)
    assert pl.step(p, LIMIT_A, 0.002, 0, ON, ON.time_s).plateau.ended == "centred (-1.0 mm from it)"


def test_no_edge_within_the_range_goes_back_to_where_it_started() -> None:
    p, read_at, _ = _centre(0.0, 0.050)  # a plateau wider than the region the search may go to
    assert p.ended.startswith("no edge within 35 mm on the left") and p.goal_m == read_at[0]
    # the last step out ends at the range
    assert (max(read_at) - read_at[0]) * 1000 == pytest.approx(ON.range_mm)


@pytest.mark.parametrize(
    ("cfg", "why"),
    [
        (pl.PlateauConfig(on=True, probes=5), "no probes left (5) before both edges"),
        (pl.PlateauConfig(on=True, time_s=9.0), "no time left (9 s) before both edges"),
    ],
)
def test_a_spent_budget_goes_back_to_where_it_started(cfg: pl.PlateauConfig, why: str) -> None:
    p, read_at, _ = _centre(0.004, 0.011, cfg)
    assert p.ended.startswith(why) and p.goal_m == read_at[0] == read_at[-1]


def test_the_moves_to_a_position_keep_the_gap_and_heading_it_started_with() -> None:
    """From a base turned 0.5 deg and 1 mm back from where the centring started, to the coil
    6 mm sideways: the moves end with the base at the start's distance and heading, and the
    coil (0.18 m ahead) where it was told."""
    from tropha_cli.geometry.transforms import Pose2D

    hold = Pose2D(-0.004, 0.002, math.radians(0.3))
    stance = Pose2D(-0.005, 0.001, math.radians(0.8))
    pose = stance
    for plan in pl.moves_to(stance, hold, 0.006, 0.18, ON):
        pose = pose.compose(Pose2D(0, 0, plan.rotate1_rad)).compose(Pose2D(plan.straight_m, 0, 0))
        pose = pose.compose(Pose2D(0, 0, plan.rotate2_rad))
    assert pose.x_m == pytest.approx(hold.x_m, abs=1e-9)
    assert pose.theta_rad == pytest.approx(hold.theta_rad, abs=1e-9)
    assert pl.coil_sideways_m(pose, 0.18) == pytest.approx(0.006, abs=1e-9)
    # A heading within the smallest turn worth a move is kept: the coil still goes where told
    near = Pose2D(-0.004, 0.001, hold.theta_rad + math.radians(0.1))
    pose = near
    plans = pl.moves_to(near, hold, 0.006, 0.18, ON)
    assert all(p.rotate1_rad != 0 for p in plans)  # zig-zags only, no turn of its own
    for plan in plans:
        pose = pose.compose(Pose2D(0, 0, plan.rotate1_rad)).compose(Pose2D(plan.straight_m, 0, 0))
        pose = pose.compose(Pose2D(0, 0, plan.rotate2_rad))
    # within 1 um: the drive left out (0.03 mm) and the 0.1 deg tilt of the zig-zags
    assert pl.coil_sideways_m(pose, 0.18) == pytest.approx(0.006, abs=1e-6)


def test_an_old_log_does_not_centre_and_the_setting_round_trips() -> None:
    old = ProcedureConfig().to_json()
    del old["plateau"]
    assert not ProcedureConfig.from_json(old).plateau.on
    on = ProcedureConfig(plateau=ON)
    assert ProcedureConfig.from_json(on.to_json()) == on
    bad = {**on.to_json(), "plateau": {**on.to_json()["plateau"], "on": "yes"}}
    with pytest.raises(ValueError, match="plateau.on must be true or false"):
        ProcedureConfig.from_json(bad)


def test_a_mount_off_sideways_is_centred_by_the_current_and_the_log_replays(
    sim_world: Path, tmp_path: Path, capsys
) -> None:
    """The camera mount 8 mm off sideways after the references were trained: the marker's
    alignment leaves the coils about 8 mm apart, charging at the charger's limit all the same.
    Centring on the plateau brings them within 3 mm; the log replays decision for decision."""
    log = tmp_path / "centre.mcap"
    base = ["dock", "--sim", str(sim_world), "--seed", "1", "--json",
            "--error", "mount_y_mm=8", "--error", "refs_before_error=1"]  # fmt: skip
    code, out, _ = run_main(base, capsys)
    marker_only = json.loads(out)["results"]
    assert code == 0 and abs(marker_only["misalignment"]["lateral_mm"]) > 6.0
    code, out, _ = run_main([*base, "--centre-on-plateau", "--log", str(log)], capsys)
    centred = json.loads(out)["results"]
    assert code == 0 and "centred at" in centred["message"]
    assert abs(centred["misalignment"]["lateral_mm"]) < 3.0
    assert centred["current_a"] >= 0.95 * LIMIT_A
    code, out, _ = run_main(["dock", "--replay", str(log), "--check"], capsys)
    assert code == 0 and "agrees" in out
