"""``tropha dock --live`` hardware in the loop: the real drivers over ptys against the simulators."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from cli_runner import run_main
from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture


def _main(args: list[str], capsys) -> tuple[int, str, str]:
    return run_main(args, capsys)


def test_live_docking_in_the_loop_writes_a_log_that_replays(
    live_profile: Path, tmp_path: Path, capsys
) -> None:
    log = tmp_path / "live.mcap"
    code, out, err = _main(
        ["dock", "--live", "--profile", str(live_profile), "--log", str(log), "--json"], capsys
    )
    assert code == 0, err
    data = json.loads(out)
    assert data["trials"] == 1 and data["success_rate"] == 1.0
    assert data["recognition_accuracy"] == 1.0
    fm = data["final_misalignment"]
    assert fm["lateral_mm_p95"] <= 3.0 and fm["yaw_deg_p95"] <= 1.5  # the TRUE offset
    assert data["charging_current_a_median"] >= 0.45
    code, out, err = _main(["dock", "--replay", str(log), "--check"], capsys)
    assert code == 0 and "agrees" in out


def test_a_receiver_from_its_other_side_and_another_seed(live_profile: Path, capsys) -> None:
    args = ["dock", "--live", "--profile", str(live_profile), "--set", "sim.receiver=R4",
            "--set", "sim.seed=5", "--set", "sim.start_view_deg=200", "--json"]  # fmt: skip
    code, out, err = _main(args, capsys)
    assert code == 0, err
    assert json.loads(out)["results"]["accepted_robot"] == "R4"


@pytest.mark.slow  # 30 s: the charger's readings settle in real time, about 20 of them
def test_the_centring_on_the_plateau_in_the_loop_replays(
    live_profile: Path, tmp_path: Path, capsys
) -> None:
    """The centring on the current's plateau with the Create 2 driver against its simulator
    (whose base does not make the smallest moves), and its log replays decision for decision.
    By default the pure search and a simulated trial test it (tests/dock/test_plateau.py)."""
    log = tmp_path / "centred.mcap"
    args = ["dock", "--live", "--profile", str(live_profile), "--set", "sim.receiver=R4",
            "--set", "sim.seed=5", "--set", "sim.start_view_deg=200", "--centre-on-plateau",
            "--log", str(log), "--json"]  # fmt: skip
    code, out, err = _main(args, capsys)
    assert code == 0, err
    result = json.loads(out)["results"]
    assert result["accepted_robot"] == "R4" and "centred at" in result["message"]
    assert abs(result["misalignment"]["lateral_mm"]) <= 3.0  # the TRUE offset
    code, out, err = _main(["dock", "--replay", str(log), "--check"], capsys)
    assert code == 0 and "agrees" in out


def test_profile_mistakes_name_the_field_or_the_option(
    live_profile: Path, tmp_path: Path, capsys
) -> None:
    code, _, err = _main(["dock", "--live"], capsys)
    assert code == 2 and "--profile" in err
    code, _, err = _main(["dock", "--live", "--profile", str(tmp_path / "none.toml")], capsys)
    assert code == 3 and "does not exist" in err
    code, _, err = _main(
        ["dock", "--live", "--profile", str(live_profile), "--set", "dock.gap_mm=-1"], capsys
    )
    assert code == 2 and "--set dock.gap_mm=-1" in err and "must be >= 0" in err
    code, _, err = _main(
        ["dock", "--live", "--profile", str(live_profile), "--set", "sim.receiver=R9"], capsys
    )
    assert code == 2 and "R9" in err and "Hint:" in err
    bad = tmp_path / "bad.toml"
    bad.write_text(live_profile.read_text().replace("[dock]", "[dock]\nbnak = 1"))
    code, _, err = _main(["dock", "--live", "--profile", str(bad)], capsys)
    assert code == 3 and "dock.bnak" in err and str(bad) in err


def test_a_missing_world_says_how_to_make_it(live_profile: Path, tmp_path: Path, capsys) -> None:
    moved = tmp_path / "p.toml"
    moved.write_text(live_profile.read_text().replace('bank = "', 'bank = "missing-'))
    shutil.copy(live_profile.parent / "tropha_charger.dbc", tmp_path)
    code, _, err = _main(["dock", "--live", "--profile", str(moved)], capsys)
    assert code == 3 and "tropha sim prepare" in err


def test_the_profiles_dock_settings_apply_unless_an_option_overrides_them(
    live_profile: Path, capsys
) -> None:
    from tropha_cli.cli.dock_run import Overrides, procedure_config
    from tropha_cli.dock.run.profile import load_transmitter_profile

    sets = ("dock.min_views=3", "dock.retries=1", "dock.side_odds=5", "dock.centre_on_plateau=true")
    dock = load_transmitter_profile(live_profile, sets).dock
    assert (dock.min_views, dock.retries, dock.min_side_odds) == (3, 1, 5.0)
    assert procedure_config(Overrides().or_profile(dock)).plateau.on
    assert not procedure_config(Overrides(centre_on_plateau=False).or_profile(dock)).plateau.on
    assert not procedure_config(
        Overrides().or_profile(load_transmitter_profile(live_profile).dock)
    ).plateau.on
    config = procedure_config(Overrides(retries=2).or_profile(dock))
    assert (config.min_views, config.retries) == (3, 2)  # the option wins over the profile
    assert config.min_side_odds == 5.0
    assert procedure_config(Overrides(min_side_odds=0.0).or_profile(dock)).min_side_odds == 0.0
    args = ["dock", "--live", "--profile", str(live_profile), "--set", "dock.min_views=0"]
    code, _, err = _main(args, capsys)
    assert code == 2 and "min_views" in err, err


def test_undock_alone_in_the_loop_starts_docked_and_replays(
    live_profile: Path, tmp_path: Path, capsys
) -> None:
    log = tmp_path / "undock.mcap"
    args = [
        "dock",
        "--live",
        "--profile",
        str(live_profile),
        "--undock",
        "--json",
        "--log",
        str(log),
    ]
    code, out, err = _main(args, capsys)
    assert code == 0, err
    result = json.loads(out)["results"]
    assert result["code"] == "undocked" and result["undock"]["error_code"] == 0
    assert result["moves"] == 1 and result["misalignment"]["gap_mm"] > 200  # backed off
    code, out, _ = _main(["dock", "--replay", str(log), "--check"], capsys)
    assert code == 0 and "agrees" in out


def test_a_battery_share_needs_the_profiles_battery_signal(
    live_profile: Path, tmp_path: Path, capsys
) -> None:
    text = live_profile.read_text()
    lines = [line for line in text.splitlines() if not line.startswith("battery =")]
    profile = live_profile.parent / "no-battery.toml"
    profile.write_text("\n".join(lines) + "\n")
    args = ["dock", "--live", "--profile", str(profile), "--charge-until", "80%"]
    code, _, err = _main(args, capsys)
    assert code == 2 and "maps no battery signal" in err and "[charger]" in err, err
