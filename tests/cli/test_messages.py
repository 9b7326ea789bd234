"""Error messages that name the real mistake, and hints that can be pasted as they stand."""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_runner import run_main

from tropha_cli.cli.common import parse_angles, parse_range
from tropha_cli.errors import DataError, InputError
from tropha_cli.vision.camera_file import parse_camera_text


def test_a_start_distance_given_the_wrong_way_round_says_so(sim_world: Path, capsys) -> None:
    code, _, err = run_main(["dock", "--sim", str(sim_world), "--start-distance", "2:1"], capsys)
    assert code == 2 and "MIN 2 is more than MAX 1" in err and "--start-distance 1:2" in err


def test_a_whole_turn_whose_step_does_not_divide_it_gets_steps_that_do() -> None:
    with pytest.raises(InputError) as err:
        parse_angles("0:360:7", "--angles")
    assert "does not divide the whole turn" in err.value.message
    assert err.value.hint is not None
    assert "0:360:6 or 0:360:8" in err.value.hint and "0:357:7" in err.value.hint
    assert "364" not in err.value.hint
    for suggestion in ("0:360:6", "0:360:8", "0:357:7"):  # each hint works as given
        assert parse_angles(suggestion, "--angles")


def test_an_off_grid_angle_stop_is_never_offered_past_360() -> None:
    with pytest.raises(InputError) as err:
        parse_angles("5:358:10", "--angles")
    assert err.value.hint == "both ends are included: use --angles 5:355:10"  # not 5:365:10
    with pytest.raises(InputError) as err:  # a plain range still gets both neighbours
        parse_range("0:10:3", "--lateral")
    assert err.value.hint == "both ends are included: use --lateral 0:9:3 or 0:12:3"


def test_a_camera_file_that_is_not_yaml_quotes_the_parser_whole() -> None:
    with pytest.raises(DataError) as err:
        parse_camera_text("a: 1\nb: 2\nc: 3\nd e f\n", "cam.yaml")
    assert err.value.message.endswith("line 4: Missing ':'")
    with pytest.raises(DataError) as err:
        parse_camera_text("fx,fy,cx,cy\n500,500,320,240\n", "cam.csv")
    assert "no 'key: value' fields" in err.value.message


def test_one_process_is_singular_and_json_or_a_pipe_gets_no_progress_bar(
    sim_world: Path, capsys
) -> None:
    from tropha_cli.cli.dock_run import _where

    assert _where(1, None) == "1 process" and _where(2, None) == "2 processes"
    assert _where(4, "tcp://h:8786") == "the cluster tcp://h:8786"
    args = ["dock", "--sim", str(sim_world), "--trials", "2", "--jobs", "1", "--json"]
    code, _, err = run_main(args, capsys)
    assert code == 0 and "docking 2 trials" not in err  # stderr is not a terminal here
