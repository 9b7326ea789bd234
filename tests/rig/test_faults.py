"""Faults in the middle of a sweep: each stops safely, says what state the stage is in, keeps results."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from tropha_cli.cli import tropha
from tropha_cli.errors import ChargerError, Interrupted, StageError, TrophaError
from tropha_cli.hw.charger import ChargerReading
from tropha_cli.logs.rig_samples import read_samples, samples_path
from tropha_cli.rig.plan import point_key, serpentine
from tropha_cli.rig.profile import load_profile
from tropha_cli.rig.results import ResultsWriter, grid_text, read_results
from tropha_cli.rig.session import open_rig
from tropha_cli.rig.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "rigs" / "sim.toml"
PROFILE = load_profile(SIM)
LAT, YAW, GAP = [-4.0, -2.0, 0.0, 2.0, 4.0], [0.0, 10.0], [5.0]


@dataclass
class Aftermath:
    """How a sweep with a fault ended: the error, and the simulated rig's state right after it."""

    error: TrophaError
    enabled_after: bool  # the charger node's own state (it obeys the last command it received)
    pose_after: dict[str, float]  # where the simulated stage is
    state_after: str  # the simulated controller's state


def sweep_with_fault(tmp_path: Path, fault: Callable[[Any, int], None]) -> Aftermath:
    """Run a small sweep on the simulator; ``fault(rig, done)`` is called after each point."""
    points = serpentine(LAT, YAW, GAP)
    with open_rig(PROFILE) as rig:
        header = {"grid": grid_text(LAT, YAW, GAP), "samples": "2"}
        with ResultsWriter(tmp_path, header, resume=False, now_iso="t") as writer:
            with pytest.raises(TrophaError) as err:
                run_sweep(rig.stage, rig.charger, list(enumerate(points)), writer, None, 2, 0.0,
                          park=PROFILE.stage.park, progress=lambda done, total, row: fault(rig, done))  # fmt: skip
        # the disable command crosses a bus to the node's thread: give it a moment to arrive
        deadline = time.monotonic() + 1.0
        while rig.sim.node.enabled and time.monotonic() < deadline:
            time.sleep(0.005)
        with rig.sim.grbl_server.lock:
            after = Aftermath(err.value, rig.sim.node.enabled, rig.sim.pose(), rig.sim.grbl.state)
    return after


def rows(tmp_path: Path) -> int:
    return len(read_results(tmp_path).rows)


def rows_on_disk(results: Path) -> int:
    """Data rows written so far (lines after the column header row), while a sweep runs."""
    if not results.exists():
        return 0
    lines = [line for line in results.read_text().splitlines() if not line.startswith("#")]
    return max(len(lines) - 1, 0)


class Recorder:
    """Doubles of stage, charger, results writer and sample log that log their calls in order."""

    def __init__(self, fail_on: str | None = None) -> None:
        self.calls: list[str] = []
        self.fail_on = fail_on
        self.session, self.path, self.state = 1, Path("results.csv"), "Idle"

    def _call(self, name: str) -> None:
        self.calls.append(name)
        if name == self.fail_on:
            raise OSError(28, "No space left on device")

    def move_to(self, pose: dict[str, float]) -> dict[str, float]:
        self._call("move")
        return pose

    def stop(self) -> str:
        self._call("stop")
        return "Idle"

    def enable(self) -> None:
        self._call("enable")

    def disable(self) -> None:
        self._call("disable")

    def sample(self, n: int, after_s: float) -> list[ChargerReading]:
        self._call("sample")
        return [ChargerReading(i, 0.5, 5.0, 1, i, after_s + i) for i in range(n)]

    def write_point(self, *args: Any) -> None:
        self._call("raw samples")

    def append(self, row: dict[str, Any]) -> None:
        self._call("csv row")


def test_raw_samples_are_written_before_the_row_that_declares_the_point_done() -> None:
    rec = Recorder()
    plan = list(enumerate(serpentine([0.0, 1.0], [0.0], [5.0])))
    run_sweep(rec, rec, plan, rec, rec, samples=2, settle_s=0.0)
    point = ["move", "sample", "raw samples", "csv row"]
    assert rec.calls == ["enable", *point, *point, "disable"]


def test_an_unexpected_error_still_stops_motion_and_disables_charging() -> None:
    rec = Recorder(fail_on="csv row")  # e.g. the disk is full
    plan = list(enumerate(serpentine([0.0, 1.0], [0.0], [5.0])))
    with pytest.raises(OSError, match="No space left"):
        run_sweep(rec, rec, plan, rec, rec, samples=2, settle_s=0.0, park={"lateral_mm": 0.0})
    assert rec.calls[-2:] == ["disable", "stop"] and rec.calls.count("move") == 1  # no park


def test_serial_port_vanishing(tmp_path: Path) -> None:
    def unplug(rig: Any, done: int) -> None:
        if done == 3:
            rig.sim.grbl_server.vanish()

    after = sweep_with_fault(tmp_path, unplug)
    err, enabled = after.error, after.enabled_after
    assert isinstance(err, StageError) and err.exit_code == 4  # a device error (README)
    assert (
        "vanished" in err.message
        and "stage state: unknown" in err.message
        and "results kept" in err.message
    )
    assert rows(tmp_path) == 3 and not enabled


def test_alarm_mid_move(tmp_path: Path) -> None:
    def hard_limit(rig: Any, done: int) -> None:
        if done == 2:
            with rig.sim.grbl_server.lock:
                rig.sim.grbl.arm_alarm(1)

    after = sweep_with_fault(tmp_path, hard_limit)
    err, enabled = after.error, after.enabled_after
    assert (
        isinstance(err, StageError) and "ALARM:1 (hard limit" in err.message and err.exit_code == 4
    )
    assert "stage state: Alarm" in err.message and rows(tmp_path) == 2 and not enabled


def test_error_mid_move(tmp_path: Path) -> None:
    def error(rig: Any, done: int) -> None:
        if done == 4:
            with rig.sim.grbl_server.lock:
                rig.sim.grbl.inject_error(9)

    after = sweep_with_fault(tmp_path, error)
    err, enabled = after.error, after.enabled_after
    assert (
        isinstance(err, StageError)
        and "error:9 (G-code locked out during alarm or jog)" in err.message
    )
    assert rows(tmp_path) == 4 and not enabled


def test_can_silence(tmp_path: Path) -> None:
    seen: dict[str, bool] = {}

    def silence(rig: Any, done: int) -> None:
        if done == 2:
            seen["enabled_before"] = rig.sim.node.enabled
            rig.sim.node.silent = True  # stops sending; it still obeys commands it receives

    after = sweep_with_fault(tmp_path, silence)
    err = after.error
    assert isinstance(err, ChargerError) and "CHG_Status" in err.message and "10 ms" in err.message
    assert err.exit_code == 4
    assert "stage state: Idle" in err.message and rows(tmp_path) == 2
    # charging was on while measuring, and the sweep's stop turned it off at the node
    assert seen["enabled_before"] and not after.enabled_after


def test_ctrl_c_stops_disables_parks_and_keeps_results(tmp_path: Path) -> None:
    seen: dict[str, Any] = {}

    def interrupt(rig: Any, done: int) -> None:
        if done == 4:  # at the 4th point, lateral 2 mm: away from the park pose (lateral 0)
            seen["pose"] = rig.sim.pose()
            raise KeyboardInterrupt

    after = sweep_with_fault(tmp_path, interrupt)
    err = after.error
    assert isinstance(err, Interrupted) and err.exit_code == 130
    assert "stage state: Idle" in err.message and "--resume" in (err.hint or "")
    assert rows(tmp_path) == 4 and not after.enabled_after
    assert seen["pose"]["lateral_mm"] == pytest.approx(2.0)
    # parked: [stage.park] of rigs/sim.toml, on whole steps (yaw 0 = step -800 of 8.889/deg)
    park = {"lateral_mm": 0.0, "yaw_deg": 90 - 800 / 8.889, "gap_mm": 5.0}
    assert after.pose_after == pytest.approx(park, abs=1e-5) and after.state_after == "Idle"


def test_kill_9_mid_sweep_then_resume_measures_every_point_once(tmp_path: Path) -> None:
    run = tmp_path / "run"
    args = ["rig", "sweep", "--rig", str(SIM), "--lateral", "-6:6:1", "--yaw", "-10:10:10", "--samples", "2",
            "--settle-ms", "30", "-o", str(run)]  # fmt: skip
    proc = subprocess.Popen([sys.executable, "-m", "tropha_cli", *args], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    results = run / "results.csv"
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            if rows_on_disk(results) >= 6:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep ended before it could be killed"
    finally:
        if proc.poll() is None:  # else the assertion above says why it ended
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    before = len(read_results(run).rows)
    assert 5 <= before < 39
    result = CliRunner().invoke(tropha, [*args, "--resume", "--json"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    res = read_results(run)
    keys = [point_key(r) for r in res.rows]
    assert len(keys) == len(set(keys)) == 13 * 3  # every point exactly once
    assert {r["session"] for r in res.rows} == {1.0, 2.0}
    killed = list(read_samples(samples_path(run, 1)))  # readable up to the kill
    first = {int(r["index"]) for r in res.rows if r["session"] == 1.0}
    assert first <= {s["point_index"] for s in killed}  # a point's row only after its samples
    assert 2 * before <= len(killed) <= 2 * (before + 1)  # at most one point more, never less
    assert len(list(read_samples(samples_path(run, 2)))) == 2 * (39 - before)
    assert (
        (run / "profile-001.toml").read_bytes()
        == SIM.read_bytes()
        == (run / "profile-002.toml").read_bytes()
    )


def test_ctrl_c_on_the_command_line_exits_130_and_keeps_results(tmp_path: Path) -> None:
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "tropha_cli", "rig", "sweep", "--rig", str(SIM), "--lateral", "-6:6:1",
           "--yaw", "-10:10:10", "--samples", "2", "--settle-ms", "30", "-o", str(run)]  # fmt: skip
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    results = run / "results.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and rows_on_disk(results) < 4:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "Error: interrupted after" in err and "stage state: Idle" in err and "--resume" in err
    assert 3 <= len(read_results(run).rows) < 39
