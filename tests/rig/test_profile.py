"""Rig profiles: the shipped one loads; bad fields are errors naming the field and the file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tropha_cli.errors import DataError, InputError
from tropha_cli.rig.profile import check_pose, load_profile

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
        ("homing = true", "homing = 1", "field 'stage.homing' must be bool"),
        ('axis = "Y"', 'axis = "A"', "field 'stage.axes.yaw.axis' is 'A'; GRBL 1.1 has axes X, Y, Z"),
        ('axis = "Y"', 'axis = "X"', "uses X, already used by lateral"),
        ("[stage.axes.gap]", "[stage.axes.pitch]", "unknown field 'stage.axes.pitch'"),
        ('interface = "virtual"', "", "missing field 'charger.interface'"),
        ('current = { message = "CHG_Status", signal = "CHG_Current" }', 'current = { message = "CHG_Status" }',
         "missing field 'charger.current.signal'"),
        ("min = -40.0", "min = 50.0", "field 'stage.axes.lateral.min' (50.0) is above max"),
        ("noise_a = 0.002", "noise_a = -1", "field 'sim.noise_a' must be positive"),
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
    with pytest.raises(DataError, match="unknown field 'stage.settle'"):
        load_profile(SIM, ["stage.settle=5"])
    with pytest.raises(InputError, match="not FIELD=VALUE"):
        load_profile(SIM, ["stage.settle_ms"])


def test_missing_file_and_bad_toml(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        load_profile(tmp_path / "none.toml")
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
