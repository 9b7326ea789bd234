"""``tropha sim prepare`` and ``tropha dock --sim``: results for people and scripts, bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from cli_runner import run_main

from tropha_cli.sim.world.prepare import is_world_folder


def _main(args: list[str], capsys) -> tuple[int, str, str]:
    return run_main(args, capsys)


def test_prepare_writes_a_world_with_the_users_files(sim_world: Path) -> None:
    for name in (
        "world.toml",
        "camera.yaml",
        "mount.toml",
        "receivers.bank",
        "bank-src/robots.toml",
    ):
        assert (sim_world / name).is_file(), name
    assert sorted(p.name for p in (sim_world / "refs").iterdir()) == [
        "R1.dock.toml", "R2.dock.toml", "R3.dock.toml", "R4.dock.toml"
    ]  # fmt: skip


def test_one_trial_prints_a_trace_and_json_has_the_summary(sim_world: Path, capsys) -> None:
    code, out, _ = _main(["dock", "--sim", str(sim_world), "--seed", "3"], capsys)
    assert code == 0
    assert "identify" in out and "estimate" in out and "DOCKED" in out and "[true:" in out
    code, out, _ = _main(["dock", "--sim", str(sim_world), "--seed", "3", "--json"], capsys)
    data = json.loads(out)
    for key in ("trials", "success_rate", "recognition_accuracy", "final_misalignment",
                "charging_current_a_median", "moves_median", "sim_time_s_median", "failures", "wall_s"):  # fmt: skip
        assert key in data, key
    assert data["trials"] == 1 and data["success_rate"] == 1.0
    assert set(data["final_misalignment"]) >= {"lateral_mm_p95", "yaw_deg_p95", "gap_mm_median"}


def test_several_trials_on_two_processes(sim_world: Path, capsys, tmp_path: Path) -> None:
    args = ["dock", "--sim", str(sim_world), "--trials", "3", "--jobs", "2", "--json",
            "--log-dir", str(tmp_path / "logs"), "--plot", str(tmp_path / "trials.png")]  # fmt: skip
    code, out, _ = _main(args, capsys)
    data = json.loads(out)
    assert code == 0 and data["trials"] == 3 and len(data["results"]) == 3
    assert sorted(p.name for p in (tmp_path / "logs").iterdir()) == [
        "trial-0000.mcap", "trial-0001.mcap", "trial-0002.mcap"
    ]  # fmt: skip
    assert (tmp_path / "trials.png").stat().st_size > 10_000
    # Several logs replay in parallel, with a summary.
    logs = [str(p) for p in sorted((tmp_path / "logs").iterdir())]
    code, out, _ = _main(["dock", "--replay", *logs, "--check", "--json"], capsys)
    assert code == 0 and json.loads(out)["agree"] == 3


@pytest.mark.parametrize(
    "args, message",
    [
        (["--sim", "W", "--replay", "L.mcap"], "--sim and --replay are two ways to dock"),
        (["--replay", "L.mcap", "--robot", "R1"], "--robot is for --sim, not --replay"),
        (["--replay", "L.mcap", "--trials", "4"], "--trials is for --sim, not --replay"),
        (["--sim", "W", "--check"], "--check is for --replay, not --sim"),
        (["--sim", "W", "--camera-file", "c.yaml"], "--camera-file is for --replay, not --sim"),
        (["--replay", "L.mcap", "--log", "x.mcap"], "--log is for --sim and --live, not --replay"),
    ],
)
def test_an_option_of_another_mode_is_refused(capsys, args: list[str], message: str) -> None:
    code, _, err = _main(["dock", *args], capsys)
    assert code == 2 and message in err, err


def test_prepare_keeps_out_of_a_folder_of_other_files(
    sim_world: Path, tmp_path: Path, capsys
) -> None:
    mine = tmp_path / "mydata"
    mine.mkdir()
    (mine / "camera.yaml").write_text("%YAML:1.0\n")  # the user's own calibration
    code, _, err = _main(["sim", "prepare", str(mine)], capsys)
    assert code == 3 and "is not a world 'tropha sim prepare' made" in err
    assert (mine / "camera.yaml").read_text() == "%YAML:1.0\n" and len(list(mine.iterdir())) == 1
    assert is_world_folder(sim_world)  # a world made before may be prepared again in place


def test_a_failed_docking_is_exit_code_5(sim_world: Path, capsys) -> None:
    code, out, err = _main(["dock", "--sim", str(sim_world), "--fault", "marker-covered"], capsys)
    assert code == 5 and "marker_not_found" in err
    # Several trials: the summary, then exit 5 when any did not dock (a script can tell).
    args = ["dock", "--sim", str(sim_world), "--fault", "marker-covered", "--trials", "2"]
    code, out, err = _main([*args, "--jobs", "2", "--json"], capsys)
    assert code == 5 and json.loads(out)["success_rate"] == 0.0
    assert "2 of 2 trials did not dock (marker_not_found)" in err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--robot", "R9"], "--robot 'R9'"),
        (["--start-distance", "0.1:1"], "--start-distance"),
        (["--start-distance", "far"], "MIN:MAX"),
        (["--start-view", "400"], "--start-view"),
        (["--threshold", "0.5"], "--threshold"),
    ],
)
def test_bad_options_are_named(sim_world: Path, capsys, args: list[str], message: str) -> None:
    code, _, err = _main(["dock", "--sim", str(sim_world), *args], capsys)
    assert code == 2 and message in err and "Hint:" in err


def test_a_world_of_another_version_or_no_world(sim_world: Path, tmp_path: Path, capsys) -> None:
    code, _, err = _main(["dock", "--sim", str(tmp_path)], capsys)
    assert code == 3 and "tropha sim prepare" in err
    other = tmp_path / "old"
    shutil.copytree(sim_world, other)
    text = (other / "world.toml").read_text().replace("version = 1", "version = 99")
    (other / "world.toml").write_text(text)
    code, _, err = _main(["dock", "--sim", str(other)], capsys)
    assert code == 3 and "version 99" in err


def test_a_bank_whose_robots_lack_docking_keys_is_refused(
    sim_world: Path, tmp_path: Path, capsys
) -> None:
    other = tmp_path / "w"
    shutil.copytree(sim_world, other)
    robots = other / "bank-src" / "robots.toml"
    robots.write_text(
        "\n".join(x for x in robots.read_text().splitlines() if not x.startswith("coil_xy_mm"))
    )
    code, _, _ = _main(
        ["bank", "build", str(other / "bank-src"), "-o", str(other / "receivers.bank")], capsys
    )
    assert code == 0
    code, _, err = _main(["dock", "--sim", str(other)], capsys)
    assert code == 3 and "coil_xy_mm" in err and "robots.toml" in err


def test_the_demo_docks_after_a_wrong_first_view_and_its_log_replays(
    tmp_path: Path, capsys
) -> None:
    """What ``make demo`` runs and the README shows."""
    from tropha_cli.cli.demo import main as demo

    log = tmp_path / "demo.mcap"
    demo([str(tmp_path / "demo"), str(log)])
    out = capsys.readouterr().out
    estimates = [line for line in out.splitlines() if " estimate " in line]
    first, second, third = estimates[:3]
    assert "not accepted" in first, "the first view alone must not settle the twins"
    # R1 from the second view, but its twin R2's side still fits: a third view decides
    assert "R1 at" in second and "not accepted" in second
    assert "but another side of a receiver still fits" in out
    assert "R1 at" in third and ": accepted" in third
    assert "DOCKED" in out and "agrees" in out and log.is_file()
    assert (tmp_path / "demo" / "run.png").is_file()


def test_tolerance_from_a_rig_run_sets_the_alignment_and_the_charging_current(
    sim_world: Path, tmp_path: Path, capsys
) -> None:
    run_dir = tmp_path / "run"
    code, _, err = _main(["rig", "sweep", "--rig", "sim", "--lateral", "-20:20:4", "--yaw", "-30:30:10",
                          "--settle-ms", "0", "-o", str(run_dir)], capsys)  # fmt: skip
    assert code == 0, err
    from tropha_cli.dock.calibration.rig_tolerance import MARGIN, tolerance_from_run
    from tropha_cli.dock.procedure.machine import ProcedureConfig

    tol = tolerance_from_run(run_dir)
    assert 0.005 < tol.lateral_m < 0.02 and tol.peak_current_a > 0.4  # the simulated pair's
    config = tol.apply(ProcedureConfig())
    assert config.alignment.position_tol_m == pytest.approx(MARGIN * tol.lateral_m)
    assert config.min_current_a == pytest.approx(0.9 * tol.peak_current_a)
    log = tmp_path / "run.mcap"
    args = [
        "dock",
        "--sim",
        str(sim_world),
        "--tolerance-from",
        str(run_dir),
        "--log",
        str(log),
        "--json",
    ]
    code, out, err = _main(args, capsys)
    assert code == 0, err
    from tropha_cli.dock.run.dock_log import read_dock_log

    settings = read_dock_log(log).settings["procedure"]
    assert settings["position_tol_mm"] == pytest.approx(MARGIN * tol.lateral_m * 1000)
    code, _, err = _main(
        ["dock", "--sim", str(sim_world), "--tolerance-from", str(tmp_path)], capsys
    )
    assert code == 3 and "results.csv" in err  # a folder without a run
