"""``tropha dock calibrate-mount`` and ``tropha base calibrate`` in the loop (pty base, rendered camera)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest
from cli_runner import run_main
from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture

from tropha_cli.geometry.mount_file import load_mount_file
from tropha_cli.sim.world import docking_world as world

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def profile(sim_world: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """rigs/transmitter-sim.toml pointed at the session's world, a mount file 2 deg / 10 mm off."""
    folder = tmp_path_factory.mktemp("calib")
    shutil.copy(ROOT / "rigs" / "tropha_charger.dbc", folder)
    wrong = folder / "mount.toml"
    m = world.MOUNT
    wrong.write_text(
        "[mount]\n"
        f"x_mm = {m.x_m * 1000 + 10}\ny_mm = 0.0\nz_mm = {m.z_m * 1000}\n"
        f"roll_deg = 0.0\npitch_deg = {math.degrees(m.pitch_rad)}\nyaw_deg = 2.0\n"
    )
    text = (ROOT / "rigs" / "transmitter-sim.toml").read_text()
    text = text.replace("../out/demo/world/mount.toml", str(wrong))
    text = text.replace("../out/demo/world", str(sim_world))
    path = folder / "transmitter-sim.toml"
    path.write_text(text)
    return path


def test_a_bad_sim_start_names_the_field(profile: Path, capsys) -> None:
    args = ["dock", "calibrate-mount", "--profile", str(profile), "--set", "sim.start=behind"]
    code, _, err = run_main(args, capsys)
    assert code != 0 and "start" in err and "staging" in err


def test_marker_out_of_view_is_an_error_with_a_hint(profile: Path, capsys) -> None:
    # The random start (any bearing, 1 m) usually does not see the marker; seed 3 does not.
    args = ["dock", "calibrate-mount", "--profile", str(profile), "--set", "sim.seed=3"]
    code, _, err = run_main(args, capsys)
    assert code != 0 and "marker was not seen" in err and "Hint" in err


@pytest.mark.slow
def test_calibrate_mount_in_the_loop_writes_the_true_mount(
    profile: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "mount.toml"
    args = ["dock", "calibrate-mount", "--profile", str(profile), "--set", "sim.start=staging",
            "-o", str(out), "--json"]  # fmt: skip
    code, text, err = run_main(args, capsys)
    assert code == 0, err
    assert json.loads(text)["z_observable"] is False
    got, true = load_mount_file(out), world.MOUNT
    assert abs(got.x_m - true.x_m) <= 0.003 and abs(got.y_m - true.y_m) <= 0.003
    # In the loop the pty simulator's timing and wheel slip vary run to run: measured yaw
    # errors 0.22 and 0.52 deg in two runs.
    assert abs(math.degrees(got.yaw_rad - true.yaw_rad)) <= 0.7
    assert abs(math.degrees(got.pitch_rad - true.pitch_rad)) <= 0.3
    assert got.z_m == pytest.approx(true.z_m)  # kept from the (wrong) file, which had it right


@pytest.mark.slow
def test_base_calibrate_in_the_loop_sees_a_wrong_wheel_geometry(profile: Path, capsys) -> None:
    # The simulator's true wheels: 3 % smaller diameter, and a base that turns 3 % too far.
    true_diameter, true_base = 72.0 * 0.97, 235.0 * 0.97 / 1.03
    args = ["base", "calibrate", "--profile", str(profile), "--set", "sim.start=staging",
            "--set", f"base.sim.wheel_diameter_mm={true_diameter}",
            "--set", f"base.sim.wheel_base_mm={true_base}", "--json"]  # fmt: skip
    code, text, err = run_main(args, capsys)
    assert code == 0, err
    data = json.loads(text)
    # The simulator's own seeded wheel slip (1 %) is on top; the geometry error dominates.
    assert data["turn_scale"] == pytest.approx(1.03, abs=0.01)
    assert data["distance_scale"] == pytest.approx(0.97, abs=0.01)
    assert data["wheel_diameter_mm"]["corrected"] == pytest.approx(true_diameter, rel=0.01)
    assert data["wheel_base_mm"]["corrected"] == pytest.approx(true_base, rel=0.015)
    assert data["set"][0].startswith("base.wheel_base_mm=")
