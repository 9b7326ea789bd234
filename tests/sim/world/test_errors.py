"""Real-world errors in the simulated world: each is what it says, and none is there unasked."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from cli_runner import run_main

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.run import trials as sim_trials
from tropha_cli.dock.run.inputs import DockInputs
from tropha_cli.dock.run.outcome import DockOutcome
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.sim.world import docking_world as world
from tropha_cli.sim.world.base import SimBase
from tropha_cli.sim.world.errors import NO_ERRORS, ErrorSpread, RobotErrors, parse_settings


def test_settings_are_parsed_and_mistakes_named() -> None:
    errors = parse_settings(
        ("mount_yaw_deg=1.5", "centre_shift_px=3,-2", "wheel_left=1.01"), RobotErrors, "--error"
    )
    assert errors.mount_yaw_deg == 1.5 and errors.centre_shift_px == (3.0, -2.0)
    assert errors.wheel_left == 1.01 and errors.wheel_right == 1.0 and errors.any
    assert not parse_settings((), RobotErrors, "--error").any
    for bad, words in (
        ("mount_roll=1", "FIELD one of mount_yaw_deg"),
        ("mount_yaw_deg=x", "'x' is not a number"),
        ("wheel_left=0", "a scale, > 0"),
        ("marker_hidden=1", "a share"),
        ("centre_shift_px=3", "X,Y"),
    ):
        with pytest.raises(ValueError, match=words):
            parse_settings((bad,), RobotErrors, "--error")
    with pytest.raises(ValueError, match="half-width"):
        parse_settings(("wheel=-0.01",), ErrorSpread, "--spread")


def test_a_spread_draws_each_trials_errors_within_it_and_leaves_the_trials_alone() -> None:
    spread = ErrorSpread(mount_yaw_deg=2.0, mount_x_mm=10.0, mount_y_mm=10.0)
    plain = sim_trials.draw_trials(30, 5, ("R1", "R2"))
    drawn = sim_trials.draw_trials(30, 5, ("R1", "R2"), spread=spread)
    assert [(a.receiver, a.start) for a in plain] == [(b.receiver, b.start) for b in drawn]
    yaws = [t.errors.mount_yaw_deg for t in drawn]
    assert all(abs(y) <= 2.0 for y in yaws) and max(yaws) > 1.0 and min(yaws) < -1.0
    assert all(abs(t.errors.mount_x_mm) <= 10.0 for t in drawn)
    assert drawn == sim_trials.draw_trials(30, 5, ("R1", "R2"), spread=spread)  # seeded
    assert all(t.errors == NO_ERRORS for t in plain)


def test_unequal_wheels_bend_a_straight_move_and_scale_turns() -> None:
    errors = RobotErrors(wheel_left=0.99, wheel_right=1.01)
    base = SimBase(seed=1, distance_error_frac=0.0, turn_error_frac=0.0, drift_rad_per_m=0.0,
                   turn_scale=errors.turn_scale, distance_scale=errors.distance_scale,
                   bend_rad_per_m=errors.bend_rad_per_m)  # fmt: skip
    base.drive(1.0)
    # the right wheel travels 2 cm further over the 235 mm wheel base: the heading turns left
    assert math.degrees(base.pose.theta_rad) == pytest.approx(math.degrees(0.02 / 0.235), rel=1e-9)
    assert base.odometry.theta_rad == 0.0  # odometry counts what it commanded


def test_a_hidden_share_of_the_marker_is_covered() -> None:
    receiver = world.build_receiver("R1")
    pose = world.dock_pose(receiver, 0.3)
    clear = world.DockingWorld(receiver, Pose2D(), pose).read().image
    covered = world.DockingWorld(receiver, Pose2D(), pose, marker_hidden=0.4).read().image
    changed = np.any(clear != covered, axis=2)
    assert 200 < changed.sum() < 0.1 * changed.size  # a patch over part of the board only


def test_a_mount_error_is_in_the_world_the_result_and_the_log(
    sim_world: Path, tmp_path: Path
) -> None:
    inputs = DockInputs.from_world(sim_world)
    context = inputs.context(proc.ProcedureConfig())
    errors = RobotErrors(mount_yaw_deg=1.0, mount_x_mm=10.0)
    spec = sim_trials.draw_trials(1, 3, ("R4",), (0.9, 1.1), errors=errors)[0]
    log = tmp_path / "run.mcap"
    result = sim_trials.logged_trial(spec, inputs, context, log)
    sim = result.world
    assert sim.mount.yaw_rad == pytest.approx(context.transmitter.mount.yaw_rad + math.radians(1.0))
    assert sim.mount.x_m == pytest.approx(context.transmitter.mount.x_m + 0.010)
    assert result.to_json()["errors"]["mount_yaw_deg"] == 1.0
    from tropha_cli.dock.run.dock_log import read_dock_log

    assert json.loads(read_dock_log(log).run["errors"])["mount_x_mm"] == 10.0
    # the references were trained as a user trains them: the real camera, the mount file
    believed, calibration = sim_trials.believed(context, spec)
    assert calibration == ""  # none asked
    assert believed.receivers[0].dock.mount == context.transmitter.mount
    assert not np.allclose(believed.receivers[0].dock.ca_T_m, context.receivers[0].dock.ca_T_m)


def test_dock_sim_takes_the_errors_and_refuses_a_wrong_one(sim_world: Path, capsys) -> None:
    args = ["dock", "--sim", str(sim_world), "--trials", "2", "--jobs", "1", "--json",
            "--error", "mount_yaw_deg=0.5", "--spread", "mount_x_mm=5"]  # fmt: skip
    code, out, err = run_main(args, capsys)
    assert code == 0, err
    results = json.loads(out)["results"]
    assert [r["errors"]["mount_yaw_deg"] for r in results] == [0.5, 0.5]
    assert all(abs(r["errors"]["mount_x_mm"]) <= 5 for r in results)
    code, _, err = run_main(["dock", "--sim", str(sim_world), "--error", "yaw=1"], capsys)
    assert code == 2 and "FIELD one of" in err
    code, _, err = run_main(["dock", "--replay", "x.mcap", "--error", "mount_x_mm=1"], capsys)
    assert code == 2 and "--error is for --sim" in err


def test_a_world_keeps_its_robots_errors_and_trials_run_with_them(
    sim_world: Path, tmp_path: Path, capsys
) -> None:
    """world.toml's errors (as 'sim prepare --error/--spread' writes them) are every trial's,
    the command line's on top; a bad one is refused by 'sim prepare' before any rendering."""
    import shutil

    world_dir = tmp_path / "world"
    shutil.copytree(sim_world, world_dir)
    toml = world_dir / "world.toml"
    text = toml.read_text()
    assert "errors = []" in text and "spread = []" in text  # what sim prepare writes by default
    toml.write_text(text.replace("errors = []", 'errors = ["mount_yaw_deg=0.5", "gain=0.9"]'))
    args = ["dock", "--sim", str(world_dir), "--seed", "4", "--json", "--error", "gain=0.8"]
    code, out, _ = run_main(args, capsys)
    errors = json.loads(out)["results"]["errors"]
    assert errors["mount_yaw_deg"] == 0.5 and errors["gain"] == 0.8  # the command line's on top
    code, _, err = run_main(["sim", "prepare", str(tmp_path / "new"), "--error", "tilt=1"], capsys)
    assert code == 2 and "--error 'tilt=1'" in err and not (tmp_path / "new").exists()


def test_a_robot_that_calibrates_its_mount_docks_on_what_it_measured_and_replays(
    sim_world: Path, tmp_path: Path
) -> None:
    # A mount bumped after the references were trained (2 deg, 10 mm), no current-seeking:
    # the robot measures its mount in front of the marker, and the log holds what it measured.
    from tropha_cli.dock.run.dock_log import read_dock_log
    from tropha_cli.dock.run.replay_file import replay_file

    inputs = DockInputs.from_world(sim_world)
    context = inputs.context(proc.ProcedureConfig(seek=proc.SeekConfig(moves=0)))
    errors = RobotErrors(mount_yaw_deg=2.0, mount_x_mm=10.0, mount_y_mm=-10.0, refs_before_error=1)
    spec = sim_trials.draw_trials(1, 3, ("R4",), (0.9, 1.1), errors=errors, calibrate_mount=True)[0]
    file_mount = context.transmitter.mount
    robot, calibration = sim_trials.believed(context, spec)
    measured = robot.transmitter.mount
    assert calibration == "measured"
    true = errors.true_mount(file_mount)
    assert math.degrees(abs(measured.yaw_rad - true.yaw_rad)) < 0.3  # the file is 2 deg off
    assert 1000 * math.hypot(measured.x_m - true.x_m, measured.y_m - true.y_m) < 3.0  # 14 mm
    log = tmp_path / "run.mcap"
    result = sim_trials.logged_trial(spec, inputs, context, log)
    assert result.docked and result.to_json()["calibrate_mount"] is True
    assert result.to_json()["mount_calibration"] == "measured"
    assert read_dock_log(log).run["calibrate_mount"] == "true"
    assert read_dock_log(log).run["mount_calibration"] == "measured"
    assert DockInputs.from_log(read_dock_log(log)).transmitter.mount.yaw_rad == pytest.approx(
        measured.yaw_rad, abs=1e-9
    )
    assert replay_file(log)["agrees"]


def test_a_mount_calibration_that_loses_the_marker_says_so(sim_world: Path) -> None:
    """A marker with a column of its corners covered is never found: the robot's calibration
    fails, it docks with the mount file's mount, and the result and summary say so."""
    inputs = DockInputs.from_world(sim_world)
    context = inputs.context(proc.ProcedureConfig())
    errors = RobotErrors(mount_yaw_deg=2.0, marker_hidden=0.2)
    spec = sim_trials.draw_trials(1, 3, ("R4",), (0.9, 1.1), errors=errors, calibrate_mount=True)[0]
    robot, calibration = sim_trials.believed(context, spec)
    assert robot.transmitter.mount == context.transmitter.mount
    assert calibration.startswith("failed, docked with the mount file's mount: ")
    assert "marker" in calibration  # the calibration's own reason
    outcome = DockOutcome("docked", "", "charge", "R4", 0.5, 0, 0, 0, 1.0,
                                     trial=spec, mount_calibration=calibration)  # fmt: skip
    assert outcome.to_json()["mount_calibration"] == calibration
    assert sim_trials.summarise([outcome], 1.0)["mount_calibrations_failed"] == 1
