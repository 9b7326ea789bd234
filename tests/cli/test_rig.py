"""``tropha rig``: every command end to end on the simulator, and user mistakes as clear errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture

from tropha_cli.cli import main, tropha
from tropha_cli.rig.results import read_results

ROOT = Path(__file__).resolve().parents[2]
SIM = str(ROOT / "rigs" / "sim.toml")
COMMANDS = ["sweep", "status", "home", "move", "monitor", "report", "sim"]


def run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(tropha, list(args), catch_exceptions=False)
    return result.exit_code, result.output


def fail(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exit_info:
        main(list(args))
    return int(exit_info.value.code or 0), capsys.readouterr().err


@pytest.mark.parametrize("command", COMMANDS)
def test_help(command: str) -> None:
    code, out = run("rig", command, "--help")
    assert code == 0 and "Usage:" in out


def test_sweep_starts_without_opencv(tmp_path: Path) -> None:
    code = (
        "import sys\nfrom tropha_cli.cli import main\n"
        f"main(['rig', 'sweep', '--rig', {SIM!r}, '--lateral', '0,1', '-o', {str(tmp_path / 'r')!r}])\n"
        "assert 'cv2' not in sys.modules, 'rig sweep imported OpenCV'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, cwd=ROOT)


def test_sweep_then_report(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    code, out = run("rig", "sweep", "--rig", SIM, "--lateral", "-16:16:4", "--yaw", "-30:30:15", "--samples", "3",
                    "--settle-ms", "0", "-o", str(run_dir), "--json")  # fmt: skip
    assert code == 0, out
    summary = json.loads(out[out.index("{") :])
    assert summary["measured"] == 9 * 5 and summary["stage_state"] == "Idle"
    results = read_results(run_dir)
    assert results.header["controller"] == "Grbl 1.1h ['$' for help]"
    assert len(results.header["dbc_sha256"]) == 64 and results.header["tropha_version"]
    assert all(r["samples"] == 3 and r["lost_frames"] == 0 for r in results.rows)
    assert results.header["stage_steps_per_unit"] == "$100=400.000 $101=8.889 $102=400.000"
    # yaw +-30 is machine Y -120 / -60: steps -1066.68 / -533.34 -> -1067 / -533 of 8.889 per degree
    reached = {r["yaw_deg"]: r["reached_yaw_deg"] for r in results.rows}
    assert reached[-30.0] == pytest.approx(-30.036) and reached[30.0] == pytest.approx(30.038)
    from tropha_cli.logs import LogReader

    window = {int(r["index"]): (r["t_start_ns"], r["t_end_ns"]) for r in results.rows}
    with LogReader(run_dir / "samples-001.mcap") as log:
        raw = [(x.message.point_index, x.log_time_ns) for x in log.messages()]
    assert len(raw) == 3 * 45
    for point_index, log_time in raw:  # each raw sample was sent while its point was being sampled
        start, end = window[point_index]
        assert start - 1000 <= log_time <= end + 1000  # 1 us: ns times read back as floats
    code, out = run("rig", "report", str(run_dir), "--json")
    assert code == 0, out
    rep = json.loads(out)
    assert {"peak_current_a", "lateral_tolerance_mm", "yaw_tolerance_deg", "points"} <= set(rep)
    assert rep["points"] == 45 and 0.4 < rep["peak_current_a"] <= 0.55
    assert 4.0 <= rep["lateral_tolerance_mm"] <= 16.0
    assert Path(rep["png"]).stat().st_size > 10_000
    # yaw -15 is step -933.345 -> -933 = -14.961: the farthest of the grid's yaws from its step
    assert rep["reached_max_offset"] == pytest.approx(
        {"lateral_mm": 0.0, "yaw_deg": 0.039, "gap_mm": 0.0}
    )
    code, out = run("rig", "report", str(run_dir))
    assert code == 0 and "lateral" in out and "paper needs 10 mm" in out
    assert "to within lateral 0 mm, yaw 0.039 deg, gap 0 mm (whole motor steps)" in out


def test_status_home_move_monitor() -> None:
    code, out = run("rig", "status", "--rig", SIM, "--json")
    assert code == 0, out
    status = json.loads(out)
    assert (
        set(status["stage"]) >= {"state", "lateral_mm", "yaw_deg", "gap_mm"}
        and status["stage"]["state"] == "Idle"
    )
    assert status["charger"]["current_a"] == 0.0 and status["charger"]["period_ms"] == 10.0
    assert status["charger"]["status_text"] == "CHG_State = 0 (off)"  # the DBC's value name
    assert "status CHG_State = 0 (off)" in run("rig", "status", "--rig", SIM)[1]
    code, out = run("rig", "home", "--rig", SIM)
    # yaw 0 is machine Y -90 = step -800.01 of 8.889 per degree: -800 = -89.99887, printed -89.999
    assert code == 0 and "homed" in out and "parked at lateral 0 mm  yaw 0.001 deg  gap 5 mm" in out
    code, out = run("rig", "move", "--rig", SIM, "--lateral", "5", "--yaw", "10", "--json")
    assert code == 0, out
    # yaw 10: Y -80 = step -711.12 -> -711 = -79.98650, printed -79.987: 10.013 reached
    assert json.loads(out) == {
        "stage": {"state": "Idle", "lateral_mm": 5.0, "yaw_deg": 10.013, "gap_mm": 5.0},
        "target": {"lateral_mm": 5.0, "yaw_deg": 10.0},
    }
    code, out = run(
        "rig", "monitor", "--rig", SIM, "--duration", "0.3", "--rate", "20", "--enable", "--json"
    )
    assert code == 0, out
    lines = [json.loads(line) for line in out.splitlines()]
    assert (
        len(lines) >= 3
        and lines[-1]["frames"] > lines[0]["frames"]
        and lines[-1]["lost_frames"] == 0
    )


def test_sim_prints_its_ptys() -> None:
    code, out = run("rig", "sim", "--duration", "0.2")
    assert code == 0 and "GRBL 1.1 stage : /dev/" in out and "SLCAN charger  : /dev/" in out


def test_bad_profile_field(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "rig.toml"
    bad.write_text(Path(SIM).read_text().replace("settle_ms = 20", "settle_ms = 20\nsettle = 5"))
    code, err = fail(capsys, "rig", "status", "--rig", str(bad))
    assert (
        code == 3
        and "unknown field 'stage.settle'" in err
        and str(bad) in err
        and "Traceback" not in err
    )


def test_grid_outside_soft_limits_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, err = fail(
        capsys, "rig", "sweep", "--rig", SIM, "--lateral", "0:50:10", "-o", str(tmp_path / "r")
    )
    assert code == 2 and "lateral_mm = 50 mm is outside the soft limits -40 .. 40" in err
    assert not (tmp_path / "r").exists()  # refused before anything was opened or written


def test_grid_refused_before_connecting_when_the_gap_is_the_stage_s(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    no_park_gap = tmp_path / "rig.toml"
    no_park_gap.write_text(Path(SIM).read_text().replace("\ngap = 5.0\n", "\n"))
    dbc = (ROOT / "rigs" / "tropha_charger.dbc").read_bytes()
    (tmp_path / "tropha_charger.dbc").write_bytes(dbc)
    sweep = ["rig", "sweep", "--rig", str(no_park_gap), "-o", str(tmp_path / "r")]
    code, err = fail(capsys, *sweep, "--yaw", "-60:0:30", "--stage-port", "/dev/ttyNOPE0")
    assert code == 2 and "yaw_deg = -60 deg is outside the soft limits" in err  # port never opened
    code, out = run(*sweep, "--yaw", "0:30:30", "--json")
    assert code == 0, out
    assert read_results(tmp_path / "r").header["grid"].endswith("gap_mm=5")  # the stage's gap


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("charger.enable.on=7", "charger.enable.on = 7 is outside what signal CHG_Enable carries (0..1)"),
        ("charger.command.CHG_CurrentLimit=20", "CHG_CurrentLimit carries (0..10 A)"),  # the DBC's [0|10]
        ("charger.command.CHG_CurrentLimit=100", "CHG_CurrentLimit carries (0..10 A)"),  # beyond its bits
    ],
)  # fmt: skip
def test_a_value_the_dbc_signal_cannot_carry_is_refused_before_sending(
    capsys: pytest.CaptureFixture[str], setting: str, message: str
) -> None:
    code, err = fail(capsys, "rig", "status", "--rig", SIM, "--set", setting)
    assert code == 3 and message in err and "Traceback" not in err, err
    assert "--set" in err.split("Hint:")[1]


def test_bad_dbc_names_file_and_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dbc = tmp_path / "broken.dbc"
    dbc.write_text(
        (ROOT / "rigs" / "tropha_charger.dbc")
        .read_text()
        .replace("BO_ 785 CHG_Status: 8", "BO_ 785 CHG_Status 8")
    )
    code, err = fail(capsys, "rig", "status", "--rig", SIM, "--dbc", str(dbc))
    assert code == 3 and "broken.dbc does not parse" in err and "line " in err


def test_a_missing_dbc_is_a_missing_file(capsys: pytest.CaptureFixture[str]) -> None:
    code, err = fail(capsys, "rig", "status", "--rig", SIM, "--dbc", "nosuch.dbc")
    assert code == 3 and "DBC file nosuch.dbc not found" in err and "--dbc" in err


def test_missing_stage_port(capsys: pytest.CaptureFixture[str]) -> None:
    code, err = fail(capsys, "rig", "home", "--rig", SIM, "--stage-port", "/dev/ttyNOPE0")
    assert code == 4 and "cannot open stage port /dev/ttyNOPE0" in err and "Hint:" in err


def test_existing_run_needs_resume(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run_dir = str(tmp_path / "r")
    assert run("rig", "sweep", "--rig", SIM, "--lateral", "0", "-o", run_dir)[0] == 0
    code, err = fail(capsys, "rig", "sweep", "--rig", SIM, "--lateral", "0", "-o", run_dir)
    assert code == 2 and "exists already" in err and "--resume" in err


def test_run_folder_that_is_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    taken = tmp_path / "results"
    taken.write_text("not a folder")
    code, err = fail(capsys, "rig", "sweep", "--rig", SIM, "--lateral", "0", "-o", str(taken))
    assert code == 2 and "is a file" in err and "Traceback" not in err


def test_command_line_overrides_are_recorded(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir = tmp_path / "r"
    sweep = ["rig", "sweep", "--rig", SIM, "--lateral", "0,1", "-o", str(run_dir)]
    main([*sweep, "--set", "stage.settle_ms=0"])
    assert read_results(run_dir).header["overrides"] == "stage.settle_ms=0"
    capsys.readouterr()
    main([*sweep, "--resume"])
    assert "started with the overrides 'stage.settle_ms=0', now 'none'" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("option", "value", "message", "hint"),
    [
        (
            "--yaw",
            "5:-5:1",
            "the step 1 has the wrong sign to go down from 5 to -5",
            "--yaw 5:-5:-1",
        ),
        (
            "--lateral",
            "0:10:3",
            "the stop 10 is not on the grid of step 3 from 0",
            "0:9:3 or 0:12:3",
        ),
        ("--lateral", "0,0,1", "lists 0 twice; each value is measured once", "--lateral 0,1"),
        ("--yaw", "0:10:0", "has step 0", "0:10:1"),
        # Not an angle option: the example is a sweep's, not a bank's 0:360:45.
        ("--lateral", "1:2", "is not a range", "e.g. --lateral -20:20:1,"),
        ("--gap", "2-10", "is not a range", "e.g. --gap 2:10:2,"),  # a gap is never negative
    ],
)
def test_bad_ranges_are_refused_naming_the_problem(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    option: str,
    value: str,
    message: str,
    hint: str,
) -> None:
    run_dir = tmp_path / "r"
    code, err = fail(capsys, "rig", "sweep", "--rig", SIM, option, value, "-o", str(run_dir))
    assert code == 2 and f"{option} {value!r}" in err and message in err, err
    assert hint in err.split("Hint:")[1] and "Traceback" not in err
    assert not run_dir.exists()  # refused before anything was opened


def test_a_grid_finer_than_a_motor_step_is_refused_before_any_motion(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The simulated rotary axis has 8.889 steps per degree: 0.4 and 0.5 deg are one step."""
    run_dir = tmp_path / "r"
    args = ["rig", "sweep", "--rig", SIM, "--lateral", "0", "-o", str(run_dir)]
    code, err = fail(capsys, *args, "--yaw", "0:1:0.1")
    assert code == 2 and "--yaw: 0.4 and 0.5 deg stop at the same motor step" in err, err
    assert "nothing was moved" in err
    assert "at least 0.115 deg" in err.split("Hint:")[1]  # a step, 0.1125, and a word's 0.001
    assert not (run_dir / "results.csv").exists()
    code, out = run(*args, "--yaw", "0:1:0.25", "--settle-ms", "0", "--samples", "1")
    assert code == 0, out  # a quarter degree is two or three whole steps
    assert len(read_results(run_dir).rows) == 5


def test_a_range_on_its_grid_keeps_both_ends() -> None:
    from tropha_cli.cli.common import parse_range

    assert parse_range("5:-5:-2.5", "--yaw") == [5.0, 2.5, 0.0, -2.5, -5.0]
    assert parse_range("0:1:0.1", "--lateral")[-1] == 1.0  # 10 steps of 0.1, despite the floats
    assert parse_range("10,0,5", "--lateral") == [10.0, 0.0, 5.0]  # a list keeps its order


# Exit codes as the README promises them: 2 bad option or value, 3 bad or missing file, 4 device.


def test_report_of_a_run_folder_without_results_is_a_missing_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    empty = tmp_path / "run"
    empty.mkdir()
    code, err = fail(capsys, "rig", "report", str(empty))
    assert code == 3 and f"no results.csv in {empty}" in err and "Hint:" in err
    code, err = fail(capsys, "rig", "report", str(tmp_path / "never-made"))
    assert code == 3 and "no results.csv in" in err


def test_report_of_a_bad_or_pointless_results_file_is_a_file_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tropha_cli.rig.results import COLUMNS

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "results.csv").write_text(
        "# tropha rig sweep results\n" + ",".join(COLUMNS[1:]) + "\n"
    )
    code, err = fail(capsys, "rig", "report", str(run_dir))
    assert code == 3 and "lacks the column 'index'" in err
    (run_dir / "results.csv").write_text("# tropha rig sweep results\n" + ",".join(COLUMNS) + "\n")
    code, err = fail(capsys, "rig", "report", str(run_dir))  # a header and no measured point
    assert code == 3 and str(run_dir / "results.csv") in err and "Traceback" not in err


def test_a_dbc_without_the_profile_s_message_is_a_file_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dbc = tmp_path / "renamed.dbc"
    dbc.write_text(
        (ROOT / "rigs" / "tropha_charger.dbc").read_text().replace("CHG_Status", "CHG_State_")
    )
    # a real bus (python-can's virtual one, nobody on it): the driver reads the DBC it is given
    code, err = fail(
        capsys, "rig", "status", "--rig", SIM, "--dbc", str(dbc), "--can-channel", "nobody"
    )
    assert code == 3 and "has no message 'CHG_Status'" in err and "renamed.dbc" in err


def test_resume_with_another_grid_is_a_bad_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir = str(tmp_path / "r")
    assert run("rig", "sweep", "--rig", SIM, "--lateral", "0,1", "-o", run_dir)[0] == 0
    code, err = fail(
        capsys, "rig", "sweep", "--rig", SIM, "--lateral", "0,2", "-o", run_dir, "--resume"
    )
    assert code == 2 and "--resume:" in err and "measured with grid" in err


def test_resuming_a_run_from_before_the_reached_columns_warns_and_completes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tropha_cli.rig.results import REACHED_COLUMNS

    run_dir = tmp_path / "r"
    sweep = [
        "rig",
        "sweep",
        "--rig",
        SIM,
        "--lateral",
        "0,1,2",
        "--settle-ms",
        "0",
        "-o",
        str(run_dir),
    ]
    main(sweep)
    path = run_dir / "results.csv"
    lines = path.read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    names = lines[at].split(",")
    keep = [i for i, name in enumerate(names) if name not in REACHED_COLUMNS]
    old = [",".join(line.split(",")[i] for i in keep) for line in lines[at : at + 2]]  # 1 point
    path.write_text("\n".join([*lines[:at], *old]) + "\n")  # as an older tropha wrote it
    capsys.readouterr()
    main([*sweep, "--resume"])
    assert "predates the reached_* columns" in capsys.readouterr().err
    results = read_results(run_dir)
    assert sorted(r["lateral_mm"] for r in results.rows) == [0.0, 1.0, 2.0]
    assert not set(REACHED_COLUMNS) & set(results.columns)  # one layout in the whole file


@pytest.mark.parametrize(
    ("args", "ready", "message"),
    [
        (
            ["monitor", "--rig", SIM, "--enable"],
            "status",
            "Error: interrupted: monitor stopped; charging disabled",
        ),
        (["sim"], "Ctrl-C to stop.", "Error: interrupted: simulator stopped"),
    ],
)
def test_ctrl_c_ends_a_rig_command_with_exit_130(args: list[str], ready: str, message: str) -> None:
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "tropha_cli", "rig", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert proc.stdout is not None
        for _ in range(50):  # it runs until interrupted: wait for its first output
            if ready in proc.stdout.readline():
                break
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130 and message in err and "Traceback" not in err, err
