"""Current-seeking final alignment: the pure search, and the procedure docking with it where the
marker alone leaves the coils too far apart (a camera mount bumped after the set-up)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from cli_runner import run_main

from tropha_cli.dock.procedure import current_seek as cs
from tropha_cli.dock.procedure.machine import ProcedureConfig

TARGET_A = 0.45
CFG = cs.SeekConfig()


def _current(at: tuple[float, float, float], optimum: tuple[float, float, float]) -> float:
    """A coupling-map-like current: a plateau at 0.5 A near the optimum, falling off as a
    Gaussian in the gap (closer), sideways and in yaw."""
    d = (
        ((at[0] - optimum[0]) * 1000 / 6.0) ** 2
        + ((at[1] - optimum[1]) * 1000 / 9.0) ** 2
        + (math.degrees(at[2] - optimum[2]) / 12.0) ** 2
    )
    return min(0.5, 0.62 * math.exp(-d / 2))


def _search(optimum, cfg=CFG, start_at=(0.0, 0.0, 0.0)):
    """Run the search against ``_current``, the robot moving exactly as planned; the readings
    and where it ended."""
    t = 0
    seek = None
    readings = []
    at = start_at
    for _ in range(100):
        current = _current(at, optimum)
        readings.append((at, current))
        if seek is None:
            seek = cs.start(current, t, TARGET_A, cfg)
        decided = cs.step(seek, current, t, TARGET_A, cfg)
        seek = decided.seek
        at = seek.at
        t += 1_000_000_000
        if decided.stopped:
            return seek, readings, decided
    raise AssertionError("the search did not end")


@pytest.mark.parametrize(
    "optimum",
    [(0.010, 0.0, 0.0), (0.0, -0.011, 0.0), (0.008, 0.009, 0.0), (0.006, -0.007, math.radians(4))],
)
def test_the_search_reaches_the_target_within_its_budget(optimum) -> None:
    seek, readings, decided = _search(optimum)
    assert decided.stopped.startswith(f"{seek.best_a:.3f} A >= 0.45")
    assert _current(seek.at, optimum) >= TARGET_A and seek.moves <= CFG.moves
    assert readings[0][1] < 0.3  # it started well below the target


def test_on_a_flat_current_it_stops_and_goes_back_to_its_best() -> None:
    """Nothing to gain in reach (the optimum far outside the region): the search ends on its
    budget or flat, back at the best reading, never outside the tolerated region."""
    seek, readings, decided = _search((0.2, 0.2, 0.0))
    assert decided.stopped and seek.at == seek.best
    for at, _ in readings:
        assert abs(at[0]) * 1000 <= CFG.range_gap_mm + 1e-9
        assert abs(at[1]) * 1000 <= CFG.range_mm + 1e-9
        assert abs(math.degrees(at[2])) <= CFG.range_deg + 1e-9
    assert seek.moves <= CFG.moves


def test_a_sideways_move_is_two_zigzags_that_keep_heading_and_distance() -> None:
    from tropha_cli.geometry.transforms import Pose2D

    plans = cs.moves_between((0.0, 0.0, 0.0), (0.0, 0.006, 0.0))
    assert len(plans) == 2
    pose = Pose2D()
    for p in plans:
        pose = pose.compose(Pose2D(0, 0, p.rotate1_rad)).compose(Pose2D(p.straight_m, 0, 0))
        pose = pose.compose(Pose2D(0, 0, p.rotate2_rad))
    assert pose.x_m == pytest.approx(0.0, abs=1e-12) and pose.y_m == pytest.approx(0.006, abs=1e-12)
    assert pose.theta_rad == pytest.approx(0.0, abs=1e-12)


def test_an_old_log_has_no_search_and_todays_settings_round_trip() -> None:
    old = ProcedureConfig().to_json()
    del old["seek"]
    assert ProcedureConfig.from_json(old).seek.moves == 0
    assert ProcedureConfig.from_json(ProcedureConfig().to_json()) == ProcedureConfig()


def test_a_bumped_mount_docks_by_the_current_and_the_log_replays(
    sim_world: Path, tmp_path: Path, capsys
) -> None:
    """The camera mount 2 deg / 10 mm off after the references were trained: the marker's
    alignment stops about 10 mm short and sideways, the current is a fifth of the target. With
    the search the trial docks at the plateau; without it, it fails. The log replays."""
    log = tmp_path / "seek.mcap"
    base = ["dock", "--sim", str(sim_world), "--seed", "2", "--json", "--error", "mount_yaw_deg=2",
            "--error", "mount_x_mm=10", "--error", "refs_before_error=1"]  # fmt: skip
    code, out, _ = run_main([*base, "--log", str(log)], capsys)
    result = json.loads(out)["results"]
    assert code == 0 and result["code"] == "docked" and "current-seeking" in result["message"]
    assert result["current_a"] >= 0.95 * 0.5  # at >= 95 % of the pair's peak
    code, out, _ = run_main([*base, "--seek-moves", "0"], capsys)
    assert code == 5 and json.loads(out)["results"]["code"] != "docked"
    code, out, _ = run_main(["dock", "--replay", str(log), "--check"], capsys)
    assert code == 0 and "agrees" in out
