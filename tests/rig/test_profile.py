"""Rig profiles: the shipped one loads; bad fields are errors naming the field and the file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tropha_cli.errors import DataError, InputError
from tropha_cli.hw.stage_config import check_pose
from tropha_cli.rig.profile import BUILTIN, BUILTIN_PROFILES, load_profile

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "rigs" / "sim.toml"


def variant(tmp_path: Path, old: str, new: str) -> Path:
    text = SIM.read_text()
    assert old in text
    path = tmp_path / "rig.toml"
    path.write_text(text.replace(old, new, 1))
    (tmp_path / "tropha_charger.dbc").write_bytes(
        (ROOT / "rigs" / "tropha_charger.dbc").read_bytes()
    )
    return path


def test_sim_profile_loads() -> None:
    p = load_profile(SIM)
    assert (
        p.simulated
        and p.stage.axes["yaw_deg"].axis == "Y"
        and p.stage.axes["lateral_mm"].origin == -50.0
    )
    assert p.charger.dbc == ROOT / "rigs" / "tropha_charger.dbc"  # relative to the profile
    assert p.charger.current.signal == "CHG_Current" and p.charger.period_ms is None
    assert len(p.sha256) == 64


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("baud = 115200", "baud = 115200\nbaudrate = 9600", "unknown field 'stage.baudrate'"),
        ("homing = true", "homing = 1", "field 'stage.homing' must be true or false"),
        ('axis = "Y"', 'axis = "A"', "field 'stage.axes.yaw.axis' is 'A'; GRBL 1.1 has axes X, Y, Z"),
        ('axis = "Y"', 'axis = "X"', "uses X, already used by lateral"),
        ("[stage.axes.gap]", "[stage.axes.pitch]", "unknown field 'stage.axes.pitch'"),
        ('interface = "virtual"', "", "missing field 'charger.interface'"),
        ('current = { message = "CHG_Status", signal = "CHG_Current" }', 'current = { message = "CHG_Status" }',
         "missing field 'charger.current.signal'"),
        ("min = -40.0", "min = 50.0", "field 'stage.axes.lateral.min' (50.0) is above max"),
        ("noise_a = 0.002", "noise_a = -1", "field 'sim.noise_a' must be >= 0"),
    ],
)  # fmt: skip
def test_bad_fields_are_named(tmp_path: Path, old: str, new: str, message: str) -> None:
    path = variant(tmp_path, old, new)
    with pytest.raises(DataError) as err:
        load_profile(path)
    assert message in err.value.message and str(path) in err.value.message


def test_set_overrides_any_field_and_is_checked(tmp_path: Path) -> None:
    p = load_profile(SIM, ["stage.settle_ms=50", "charger.options.sleep_after_open=0", "sim.seed=7",
                           "stage.port=/dev/ttyACM0"])  # fmt: skip
    assert (
        p.stage.settle_ms == 50.0
        and p.charger.options == {"sleep_after_open": 0}
        and p.sim.seed == 7
    )
    assert p.stage.port == "/dev/ttyACM0"
    with pytest.raises(InputError, match="--set stage.settle=5: unknown field 'stage.settle'"):
        load_profile(SIM, ["stage.settle=5"])
    with pytest.raises(InputError, match="not FIELD=VALUE"):
        load_profile(SIM, ["stage.settle_ms"])


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("stage.settle_ms=abc", "--set stage.settle_ms=abc: field 'stage.settle_ms' must be a number, not 'abc'"),
        ("stage.homing=1", "--set stage.homing=1: field 'stage.homing' must be true or false"),
        ("sim.noise_a=-1", "--set sim.noise_a=-1: field 'sim.noise_a' must be >= 0"),
        ("stage.settle_ms=-5", "--set stage.settle_ms=-5: field 'stage.settle_ms' must be >= 0"),
        ("charger.enable.signal=7", "--set charger.enable.signal=7: field 'charger.enable.signal' must be a string"),
        ("stage.axes.yaw.axis=A", "--set stage.axes.yaw.axis=A: field 'stage.axes.yaw.axis' is 'A'"),
        ("charger.current={ message = 'CHG_Status' }", "missing field 'charger.current.signal'"),
        ("stage.port.x=1", "'stage.port' is a value, not a table"),
    ],
)  # fmt: skip
def test_a_bad_set_value_names_the_option_not_the_file(setting: str, message: str) -> None:
    """Issue: a bad --set value was reported as a field of the profile file (exit code 3)."""
    with pytest.raises(InputError) as err:
        load_profile(SIM, [setting])
    assert message in err.value.message
    assert str(SIM) not in err.value.message and err.value.exit_code == 2
    assert err.value.message.startswith(f"--set {setting}")


def test_the_same_bad_value_in_the_file_names_the_file(tmp_path: Path) -> None:
    path = variant(tmp_path, "settle_ms = 20", 'settle_ms = "abc"')
    with pytest.raises(DataError) as err:
        load_profile(path)
    assert err.value.message.startswith(f"{path}: field 'stage.settle_ms' must be a number")
    # a --set elsewhere does not make the file's own mistake a command-line one
    with pytest.raises(DataError):
        load_profile(path, ["sim.seed=3"])


def test_builtin_sim_profile_needs_no_clone(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # no rigs/ folder here
    p = load_profile("sim")
    assert p.path == BUILTIN_PROFILES["sim"] and p.charger.dbc.is_file() and p.simulated
    shipped = load_profile(SIM)
    assert (p.stage, p.charger.enable, p.sim) == (
        shipped.stage,
        shipped.charger.enable,
        shipped.sim,
    )
    # the editable example and the packaged profile are the same text (edit both, or neither)
    assert BUILTIN_PROFILES["sim"].read_bytes() == SIM.read_bytes()
    assert (BUILTIN / "tropha_charger.dbc").read_bytes() == (
        ROOT / "rigs" / "tropha_charger.dbc"
    ).read_bytes()
    (tmp_path / "sim").mkdir()  # a folder named sim is not a profile: the built-in still wins
    assert load_profile("sim").path == BUILTIN_PROFILES["sim"]


def test_builtin_profile_is_package_data() -> None:
    import configparser

    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    patterns = cfg["options.package_data"]["tropha_cli"].split()
    shipped = [p.relative_to(ROOT / "tropha_cli").as_posix() for p in BUILTIN.iterdir()]
    assert all(any(Path(f).match(pat) for pat in patterns) for f in shipped) and shipped


def test_missing_file_and_bad_toml(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="does not exist") as err:
        load_profile(tmp_path / "none.toml")
    assert "--rig sim" in (err.value.hint or "")
    bad = tmp_path / "bad.toml"
    bad.write_text("[stage\n")
    with pytest.raises(DataError, match="bad.toml is not valid TOML"):
        load_profile(bad)


def test_overrides_and_pose_checks() -> None:
    p = load_profile(SIM).with_overrides(stage_port="/dev/ttyACM0", can_interface="slcan", can_channel="/dev/ttyUSB0",
                                         dbc="other.dbc", can_bitrate=None)  # fmt: skip
    assert (p.stage.port, p.charger.interface, p.charger.channel, p.charger.dbc) == (
        "/dev/ttyACM0", "slcan", "/dev/ttyUSB0", Path("other.dbc"))  # fmt: skip
    assert not p.simulated
    check_pose(p.stage, {"lateral_mm": 40.0, "yaw_deg": -45.0, "gap_mm": 2.0})
    with pytest.raises(InputError, match="yaw_deg = 46 deg is outside the soft limits -45 .. 45"):
        check_pose(p.stage, {"yaw_deg": 46.0})
