"""Centring on the current's plateau: the pure search against a charger that limits its current,
and the procedure centring a trial whose camera mount is off sideways (the current alone reads
the same there)."""

from __future__ import annotations

import json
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


def _centre(centre_m: float, half_width_m: float, cfg: pl.PlateauConfig = ON):
    """Run the centring, the robot moving exactly as planned; where it ended, every position it
    read at, and its last step."""
    t = 0
    p = pl.start(_current(0.0, centre_m, half_width_m), t)
    read_at = [0.0]
    for _ in range(100):
        decided = pl.step(p, _current(p.at_m, centre_m, half_width_m), t, cfg, cfg.time_s)
        p = decided.plateau
        read_at.append(p.at_m)
        t += 2_000_000_000
        if p.ended:
            return p, read_at, decided
    raise AssertionError("the centring did not end")


@pytest.mark.parametrize(
    ("centre_mm", "half_width_mm"),
    [(0.0, 11.0), (9.0, 11.0), (-10.3, 11.0), (4.2, 13.5), (-3.7, 8.0)],
)
def test_it_ends_halfway_between_the_edges(centre_mm: float, half_width_mm: float) -> None:
    p, read_at, decided = _centre(centre_mm / 1000, half_width_mm / 1000)
    assert "centred at" in p.ended
    # Each edge is known within half the bracket (edge_mm / 2), so the middle is too
    assert abs(p.at_m - centre_mm / 1000) * 1000 <= ON.edge_mm / 2 + 1e-9
    assert p.moves <= ON.moves and all(abs(a) * 1000 <= ON.range_mm + 1e-9 for a in read_at)
    # Its last moves take it from the last probe to the centre
    assert decided.plans and decided.reason.startswith("centring ends: the current's plateau")


def test_no_edge_within_the_range_goes_back_to_where_it_started() -> None:
    p, read_at, _ = _centre(0.0, 0.050)  # a plateau wider than the region the search may go to
    assert p.ended == "no edge within 35 mm on the left" and p.at_m == 0.0
    assert max(read_at) * 1000 == pytest.approx(ON.range_mm)  # the last step ends at the range


@pytest.mark.parametrize(
    ("cfg", "why"),
    [
        (pl.PlateauConfig(on=True, moves=8), "no moves left (8) before both edges were found"),
        (pl.PlateauConfig(on=True, time_s=9.0), "no time left (9 s) before both edges were found"),
    ],
)
def test_a_spent_budget_goes_back_to_where_it_started(cfg: pl.PlateauConfig, why: str) -> None:
    p, _, _ = _centre(0.004, 0.011, cfg)
    assert p.ended == why and p.at_m == 0.0 and p.moves <= cfg.moves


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
