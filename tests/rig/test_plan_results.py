"""Sweep planning, the results file and its resume logic, and the tolerance analysis."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tropha_cli.errors import DataError, InputError
from tropha_cli.rig.plan import (
    check_plan,
    check_resolution,
    point_key,
    remaining,
    serpentine,
    travel,
)
from tropha_cli.rig.profile import load_profile
from tropha_cli.rig.results import (
    COLUMNS,
    REACHED_COLUMNS,
    ResultsWriter,
    grid_text,
    reached_offsets,
    read_results,
)
from tropha_cli.rig.session import open_rig
from tropha_cli.rig.sweep import run_sweep
from tropha_cli.rig.tolerance import analyse, line_tolerance, to_grid

PROFILE = load_profile(Path(__file__).resolve().parents[2] / "rigs" / "sim.toml")
STAGE = PROFILE.stage
LAT = [float(x) for x in range(-20, 21)]
YAW = [float(y) for y in range(-30, 31, 5)]


def test_serpentine_visits_each_point_once_with_short_moves() -> None:
    points = serpentine(LAT, YAW, [5.0, 8.0])
    keys = [point_key(p) for p in points]
    assert len(keys) == len(set(keys)) == 41 * 13 * 2
    steps = [sum(abs(a[d] - b[d]) for d in a) for a, b in zip(points, points[1:], strict=False)]
    assert max(steps) <= 5.0  # never a long return move
    raster = [{"lateral_mm": x, "yaw_deg": y, "gap_mm": 5.0} for y in YAW for x in LAT]
    assert (
        travel(points[: 41 * 13]) == 40 * 13 + 60
    )  # no return moves: about half a raster's travel
    assert travel(points[: 41 * 13]) < 0.6 * travel(raster)


def test_plan_outside_soft_limits_is_refused_whole() -> None:
    check_plan(STAGE, serpentine(LAT, YAW, [5.0]))
    with pytest.raises(
        InputError, match=r"grid point \d+ lateral_mm = 45 mm is outside .* nothing was moved"
    ):
        check_plan(STAGE, serpentine([0.0, 45.0], [0.0], [5.0]))
    with pytest.raises(InputError, match="gap_mm = 1 mm"):
        check_plan(STAGE, serpentine([0.0], [0.0], [1.0]))


def row(i: int, pose: dict[str, float], session: int = 1) -> dict[str, float]:
    reached = {f"reached_{dof}": value + 0.001 for dof, value in pose.items()}
    return {"index": i, **pose, **reached, "current_a_mean": 0.1 * i, "current_a_std": 0.0, "current_a_min": 0.0,
            "current_a_max": 0.0, "voltage_v_mean": 4.2, "status": 1, "samples": 3, "lost_frames": 0,
            "t_start_ns": 1, "t_end_ns": 2, "session": session}  # fmt: skip


def test_results_round_trip_and_resume_after_a_torn_row(tmp_path: Path) -> None:
    points = serpentine([0.0, 1.0, 2.0], [0.0, 5.0], [5.0])
    header = {
        "grid": grid_text([0.0, 1.0, 2.0], [0.0, 5.0], [5.0]),
        "samples": "3",
        "controller": "Grbl 1.1h",
    }
    with ResultsWriter(tmp_path, header, resume=False, now_iso="t0") as w:
        for i, p in enumerate(points[:3]):
            w.append(row(i, p))
    with open(tmp_path / "results.csv", "a") as handle:
        handle.write("3,2,5,5,0.3")  # a row cut off by kill -9
    assert len(read_results(tmp_path).rows) == 3  # a report of the killed run leaves it out
    with pytest.raises(InputError, match="exists already"):
        ResultsWriter(tmp_path, header, resume=False, now_iso="t1")
    with pytest.raises(InputError, match="--resume: .* samples '3'"):
        ResultsWriter(tmp_path, {**header, "samples": "5"}, resume=True, now_iso="t1")
    with ResultsWriter(tmp_path, header, resume=True, now_iso="t1") as w:
        assert w.session == 2 and len(w.done) == 3
        todo = remaining(points, w.done)
        assert [i for i, _ in todo] == [3, 4, 5]
        for i, p in todo:
            w.append(row(i, p, w.session))
    results = read_results(tmp_path)
    assert sorted(results.column("index")) == [0, 1, 2, 3, 4, 5]
    assert results.header["controller"] == "Grbl 1.1h" and results.header["resumed"].startswith(
        "t1"
    )
    text = (tmp_path / "results.csv").read_text()
    assert ",".join(COLUMNS) in text and "lateral_mm" in COLUMNS and "current_a_mean" in COLUMNS
    assert results.rows[4]["yaw_deg"] == 5.0 and results.rows[4]["reached_yaw_deg"] == 5.001


def older_results(
    tmp_path: Path, columns: list[str]
) -> tuple[dict[str, str], list[dict[str, float]]]:
    """A results file as an older tropha wrote it: its own column row, two points measured."""
    header = {"grid": grid_text([0.0, 1.0, 2.0], [0.0], [5.0]), "samples": "3"}
    rows = [row(i, p) for i, p in enumerate(serpentine([0.0, 1.0, 2.0], [0.0], [5.0]))]
    lines = [
        "# tropha rig sweep results",
        *(f"# {k}: {v}" for k, v in header.items()),
        ",".join(columns),
    ]
    lines += [",".join(f"{r.get(c, 7.0):g}" for c in columns) for r in rows[:2]]
    (tmp_path / "results.csv").write_text("\n".join(lines) + "\n")
    return header, rows


def test_an_older_file_without_reached_columns_reads_and_resumes_in_its_own_columns(
    tmp_path: Path,
) -> None:
    old_columns = [c for c in COLUMNS if c not in REACHED_COLUMNS]
    header, rows = older_results(tmp_path, old_columns)
    assert read_results(tmp_path).columns == tuple(old_columns)  # 'rig report' reads it
    assert reached_offsets(read_results(tmp_path)) is None  # and says it cannot tell
    with ResultsWriter(tmp_path, header, resume=True, now_iso="t1") as w:
        assert w.lacks_reached and len(w.done) == 2
        w.append({**rows[2], "session": w.session})
    again = read_results(tmp_path)
    assert [r["index"] for r in again.rows] == [0, 1, 2] and again.columns == tuple(old_columns)
    assert "reached_yaw_deg" not in again.rows[2]  # written in the file's columns: CSV stays whole


def test_a_file_with_columns_this_version_does_not_know_is_not_resumed(tmp_path: Path) -> None:
    header, _ = older_results(tmp_path, [*COLUMNS, "coil_temperature_c"])
    with pytest.raises(DataError, match="'coil_temperature_c', which this tropha does not write"):
        ResultsWriter(tmp_path, header, resume=True, now_iso="t1")


def plateau_rows(
    half_width_mm: float, half_yaw_deg: float
) -> list[tuple[float, float, float, float]]:
    rows = []
    for y in YAW:
        for x in LAT:
            # 1.0 inside, linear fall to 0 over 4 units outside
            fx = np.clip(1 - max(abs(x) - half_width_mm, 0) / 4, 0, 1)
            fy = np.clip(1 - max(abs(y) - half_yaw_deg, 0) / 20, 0, 1)
            rows.append((x, y, 5.0, float(fx * fy)))
    return rows


def test_tolerance_of_a_known_plateau() -> None:
    tol = analyse(to_grid(plateau_rows(8.0, 10.0)), fraction=0.9)
    assert tol.peak_current_a == 1.0 and tol.threshold_a == pytest.approx(0.9)
    assert tol.lateral_tolerance_mm == pytest.approx(8.4)  # 8 + 0.1 * 4
    assert tol.yaw_tolerance_deg == pytest.approx(12.0)  # 10 + 0.1 * 20
    d = tol.as_dict()
    assert d["paper"] == {
        "lateral_mm": 10.0,
        "yaw_deg": 20.0,
        "lateral_ok": False,
        "yaw_ok": False,
        "box_ok": False,
    }
    assert d["points"] == 41 * 13 and not d["edge_limited"]
    wide = analyse(to_grid(plateau_rows(12.0, 35.0)))
    assert (
        wide.as_dict()["paper"]["box_ok"] and wide.edge_limited
    )  # yaw plateau reaches the grid edge
    assert wide.yaw_tolerance_deg == 30.0


def test_a_grid_too_small_for_the_paper_box_says_so() -> None:
    one_sided = [r for r in plateau_rows(12.0, 35.0) if r[0] >= 0 and r[1] == 0]  # lateral 0..20
    tol = analyse(to_grid(one_sided))
    assert tol.lateral_tolerance_mm == 0.0 and tol.edge_limited  # nothing known left of the peak
    assert tol.as_dict()["paper"]["box_ok"] is None  # not "yes": the box was not measured
    single = analyse(to_grid([(0.0, 0.0, 5.0, 0.5)]))
    assert single.edge_limited and single.box_ok is None
    narrow = analyse(to_grid([r for r in plateau_rows(2.0, 10.0) if abs(r[0]) <= 6]))
    assert narrow.box_ok is False  # a point in the box below threshold: a definite no
    # A reach that ends at the grid's edge below the paper's figure is not a "no".
    small = analyse(to_grid([r for r in plateau_rows(12.0, 35.0) if abs(r[0]) <= 4]))
    paper = small.as_dict()["paper"]
    assert small.lateral_tolerance_mm == 4.0 and paper["lateral_ok"] is None  # type: ignore[index]
    assert paper["yaw_ok"] is True  # type: ignore[index]  # a lower bound that meets it
    assert narrow.as_dict()["paper"]["lateral_ok"] is False  # type: ignore[index]  # a real edge


def test_peak_off_centre_and_noisy_plateau() -> None:
    rng = np.random.default_rng(3)
    sharp = [
        (x, y, 5.0, float(np.exp(-((x - 6) ** 2) / 20 - (y + 10) ** 2 / 400)))
        for y in YAW
        for x in LAT
    ]
    tol = analyse(to_grid(sharp))
    assert (tol.peak_lateral_mm, tol.peak_yaw_deg) == (6.0, -10.0)  # curves go through the peak
    assert tol.lateral_tolerance_mm == pytest.approx(np.sqrt(-20 * np.log(0.9)), abs=0.1)
    noisy = [(x, y, g, c + float(rng.normal(0, 0.004))) for x, y, g, c in plateau_rows(8.0, 10.0)]
    grid = to_grid(noisy)
    tol = analyse(grid)
    assert (tol.peak_lateral_mm, tol.peak_yaw_deg) == (0.0, 0.0)  # not wherever noise put the max
    # Both places are told, each with its own current (the peak current is where noise put it).
    x, y = tol.highest_lateral_mm, tol.highest_yaw_deg
    assert (x, y) != (0.0, 0.0)
    at = {(r[0], r[1]): r[3] for r in noisy}
    assert tol.peak_current_a == pytest.approx(at[(x, y)]) == pytest.approx(max(at.values()))
    assert tol.peak_point_current_a == pytest.approx(at[(0.0, 0.0)])
    assert tol.peak_point_current_a < tol.peak_current_a
    report = tol.as_dict()
    assert report["peak_at"]["current_a"] == tol.peak_point_current_a  # type: ignore[index]
    assert report["highest_at"] == {"lateral_mm": x, "yaw_deg": y, "gap_mm": grid.gap_mm}
    assert tol.lateral_tolerance_mm == pytest.approx(8.4, abs=0.3)


def test_a_flat_plateau_s_highest_is_its_peak() -> None:
    """Readings quantised by the charger tie at the highest across the plateau: the place of
    the highest is then the peak itself, not the first tie in the grid's order."""
    tol = analyse(to_grid(plateau_rows(8.0, 10.0)))
    assert (tol.peak_lateral_mm, tol.peak_yaw_deg) == (0.0, 0.0)
    assert (tol.highest_lateral_mm, tol.highest_yaw_deg) == (0.0, 0.0)
    assert tol.peak_point_current_a == tol.peak_current_a


def test_line_tolerance_is_the_reach_per_side() -> None:
    axis = np.array([-3.0, -2.0, -1.0, 0.0, 1.0, 2.0])
    values = np.array([0.0, 0.5, 1.0, 1.0, 1.0, 0.0])
    assert line_tolerance(axis, values, 0.0, 0.75) == pytest.approx((1.5, 1.25))


def test_a_sweep_on_the_simulator_measures_what_the_physics_says(tmp_path: Path) -> None:
    lat, yaw, gap = [-16.0, -8.0, 0.0, 8.0, 16.0], [-20.0, 0.0, 25.0], [5.0]
    points = serpentine(lat, yaw, gap)
    with open_rig(PROFILE) as rig:
        with ResultsWriter(tmp_path, {"grid": grid_text(lat, yaw, gap)}, False, "t") as writer:
            run_sweep(rig.stage, rig.charger, list(enumerate(points)), writer, None, 5, 0.0)
        expected = {point_key(p): rig.sim.expected_current_a(p) for p in points}
    rows = read_results(tmp_path).rows
    assert len(rows) == len(points)
    for r in rows:  # noise 2 mA (1 sigma) per sample, 1 mA steps in the DBC, 5 samples
        assert r["current_a_mean"] == pytest.approx(expected[point_key(r)], abs=0.005), r
    assert max(expected.values()) - min(expected.values()) > 0.3  # plateau and fall-off both seen
    # commanded and reached: yaw on 8.889 steps/deg (origin -90) stops on the nearest step:
    # -20 -> step -977.79 -> -978 -> -20.024; 0 -> -800.01 -> -800 -> 0.001; 25 -> -577.785 -> -578
    reached = {r["yaw_deg"]: r["reached_yaw_deg"] for r in rows}
    assert reached == pytest.approx({-20.0: -20.024, 0.0: 0.001, 25.0: 24.976}, abs=1e-9)
    assert all(r["reached_lateral_mm"] == r["lateral_mm"] for r in rows)  # 400 steps/mm: exact


def test_values_one_motor_step_merges_are_refused() -> None:
    step = 0.125  # 8 steps per degree, origin on a step

    def stop_at(dof: str, value: float) -> float | None:
        return round(value / step) * step if dof == "yaw_deg" else None

    def min_grid_step(dof: str) -> float | None:
        return 0.13

    check_resolution({"yaw_deg": [0.0, 0.25, 0.5]}, stop_at, min_grid_step)  # two steps apart
    check_resolution({"lateral_mm": [0.0, 0.01]}, stop_at, min_grid_step)  # steps unknown
    # 0.3 / 0.125 = 2.4 and 0.35 / 0.125 = 2.8: steps 2 and 3, apart; 0.4: 3.2, step 3 again.
    with pytest.raises(InputError, match=r"--yaw: 0.35 and 0.4 deg stop at the same") as err:
        check_resolution({"yaw_deg": [0.3, 0.35, 0.4]}, stop_at, min_grid_step)
    assert "--yaw step of at least 0.13 deg" in (err.value.hint or "")


def test_the_suggested_grid_step_never_shares_a_motor_step() -> None:
    """On the simulated stage (8.889 steps per degree, 3-decimal G-code words, Grbl's rounding):
    a step above one motor step can still merge two values through the words' rounding; the
    step the refusal suggests never does, wherever the grid starts."""
    with open_rig(PROFILE, charger=False) as rig:
        stage = rig.stage
        suggested = stage.min_grid_step("yaw_deg")
        assert stage.step_size("yaw_deg") < 0.1126 < suggested == 0.115
        with pytest.raises(InputError, match="16.1446 and 16.2572 deg stop at the same"):
            check_resolution(
                {"yaw_deg": [-20 + k * 0.1126 for k in range(401)]},
                stage.stop_at,
                stage.min_grid_step,
            )
        for start in np.linspace(-30.0, -29.0, 41):
            grid = [float(start + k * suggested) for k in range(500)]
            check_resolution({"yaw_deg": grid}, stage.stop_at, stage.min_grid_step)
