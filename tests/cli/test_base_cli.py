"""``tropha base``: status, turn, drive and move against the simulator a profile starts."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture

from tropha_cli.cli import main, tropha

PROFILE = str(Path(__file__).resolve().parents[2] / "rigs" / "base-sim.toml")
FAST = ["--set", "base.speed_mm_s=300", "--set", "base.turn_speed_mm_s=300",
        "--set", "base.accel_mm_s2=1500", "--set", "base.sim.slip_frac=0",
        "--set", "base.sim.time_scale=3"]  # fmt: skip


def invoke(command: str, *args: str) -> dict:
    result = CliRunner().invoke(
        tropha,
        ["base", command, "--profile", PROFILE, *FAST, "--json", *args],
        catch_exceptions=False,
    )
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_status_shows_mode_battery_safety_and_the_banner() -> None:
    status = invoke("status")["status"]
    assert status["mode"] == "Safe" and status["voltage_v"] > 10
    assert status["bump"] is None and status["cliff"] is None
    assert status["firmware"].startswith("r3_robot/tags/release")
    assert status["port"].startswith("sim://")


def test_turn_and_drive_report_odometry() -> None:
    odo = invoke("turn", "90")["status"]["odometry"]
    assert odo["theta_deg"] == pytest.approx(90, abs=1.0)
    odo = invoke("drive", "--", "-100")["status"]["odometry"]
    assert odo["x_mm"] == pytest.approx(-100, abs=3)


def test_move_runs_rotate_straight_rotate() -> None:
    out = invoke("move", "200", "200", "90")
    assert out["moved"]["rotate1_deg"] == pytest.approx(45)
    odo = out["status"]["odometry"]
    assert (odo["x_mm"], odo["y_mm"]) == pytest.approx((200, 200), abs=5)
    assert odo["theta_deg"] == pytest.approx(90, abs=1.5)


def test_human_output() -> None:
    result = CliRunner().invoke(
        tropha, ["base", "status", "--profile", PROFILE], catch_exceptions=False
    )
    assert result.exit_code == 0
    assert "mode Safe" in result.output and "safety: clear" in result.output


def test_user_mistakes_are_errors_without_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["base", "status", "--profile", str(tmp_path / "none.toml")])
    err = capsys.readouterr().err
    assert info.value.code == 3 and "does not exist" in err and "Traceback" not in err
    bad = tmp_path / "bad.toml"
    bad.write_text('[base]\nport = "/nonexistent/tty"\n', encoding="utf-8")
    with pytest.raises(SystemExit) as info:
        main(["base", "status", "--profile", str(bad)])
    err = capsys.readouterr().err
    assert info.value.code == 4 and "/nonexistent/tty" in err and "Hint:" in err
