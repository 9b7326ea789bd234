"""``tropha bank``: the commands end to end on the demo bank, and every bad input named."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from tropha_cli.cli import main, tropha
from tropha_cli.sim.world.demo import DEMO_CAMERA, demo_robots, write_sequence


def run(*args: str) -> str:
    result = CliRunner().invoke(tropha, list(args), catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return result.stdout


def fail(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    """Run through the real entry point; return the exit code and stderr."""
    with pytest.raises(SystemExit) as done:
        main(list(args))
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return int(done.value.code or 0), err


@pytest.fixture(scope="module")
def sequence(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return write_sequence(tmp_path_factory.mktemp("seq"), demo_robots()[0], 0.0, 45.0, 3)


def test_track_says_which_test_an_unaccepted_estimate_failed(
    demo_bank_file: Path, demo_bank_src: Path
) -> None:
    """R1's own bank views from its twin's side: the degree of belief passes, the side does not."""
    images = [str(demo_bank_src / "R1" / f"{a}.png") for a in (0, 45, 90)]
    out = run("bank", "track", str(demo_bank_file), *images)
    last = out.strip().splitlines()[-1]
    assert last.startswith("Not accepted: at the last image, its side only"), out
    assert "degree of belief" not in last and "(< 19)" in last


def test_info_json(demo_bank_file: Path) -> None:
    info = json.loads(run("bank", "info", str(demo_bank_file), "--json"))
    assert [r["name"] for r in info["robots"]] == ["R1", "R2", "R3", "R4"]
    assert info["angles_deg"] == [0, 45, 90, 135, 180, 225, 270, 315]
    assert all(c > 50 for r in info["robots"] for c in r["features"])
    assert info["robots"][0]["coil_view_deg"] == 90
    assert "R4" in run("bank", "info", str(demo_bank_file))


def test_query_json_has_every_state(demo_bank_file: Path, demo_bank_src: Path) -> None:
    out = json.loads(
        run(
            "bank",
            "query",
            str(demo_bank_file),
            str(demo_bank_src / "R3" / "270.png"),
            "--json",
            "--top",
            "3",
        )
    )
    assert len(out["states"]) == 32 and len(out["top"]) == 3
    assert (out["top"][0]["robot"], out["top"][0]["view_deg"]) == ("R3", 270)
    assert abs(out["top"][0]["view_est_deg"] - 270.0) < 3.0  # a bank image: its own view
    assert out["accepted"] and out["degree_of_belief"] >= 1.8
    assert sum(s["probability"] for s in out["states"]) == pytest.approx(1.0)


def test_track_resolves_the_twins_within_three_steps(
    demo_bank_file: Path, sequence: list[Path]
) -> None:
    out = json.loads(run("bank", "track", str(demo_bank_file), *map(str, sequence), "--json"))
    first = out["steps"][0]
    assert not first["accepted"] or first["robot"] != "R1", "the first view alone is ambiguous"
    assert out["accepted_at_step"] is not None and out["accepted_at_step"] <= 3
    accepted = out["steps"][out["accepted_at_step"] - 1]
    assert accepted["robot"] == "R1"
    assert accepted["view_deg"] == 45 * (out["accepted_at_step"] - 1)
    assert abs(accepted["view_est_deg"] - accepted["view_deg"]) < 5.0
    table = run("bank", "track", str(demo_bank_file), *map(str, sequence))
    assert "Accepted at step" in table


def test_track_accepts_no_sooner_than_min_views(demo_bank_file: Path, demo_bank_src: Path) -> None:
    image = str(demo_bank_src / "R3" / "270.png")  # a bank image: clear on its own
    args = ("bank", "track", str(demo_bank_file), image, image, image, "--step-deg", "0", "--json")
    paper = json.loads(run(*args, "--min-views", "1", "--side-odds", "0", "--no-settle"))
    default = json.loads(run(*args))
    assert paper["accepted_at_step"] == 1 and not paper["settle_views"]
    paper_text = run(*args[:-1], "--min-views", "1", "--side-odds", "0", "--no-settle")
    assert "The viewpoint rests on one image" in paper_text
    # One image cannot settle its viewpoint: with --min-views 1 the second image confirms it.
    assert json.loads(run(*args, "--min-views", "1"))["accepted_at_step"] == 2
    assert default["accepted_at_step"] == 2 and default["min_views"] == 2
    assert paper["min_side_odds"] == 0 and default["min_side_odds"] == 19
    odds = default["steps"][1]["side_odds"]  # accepted: its side at least 19 times as likely
    assert odds is None or odds >= 19
    assert not default["steps"][0]["accepted"] and default["steps"][0]["degree_of_belief"] >= 1.8


def test_eval_json_and_csv(
    demo_bank_file: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    queries = tmp_path / "q"
    for robot in demo_robots():
        (queries / robot.name).mkdir(parents=True)
        for angle in range(0, 360, 45):
            write_sequence(tmp_path / "tmp", robot, angle, 0, 1)
            (src,) = (tmp_path / "tmp").glob("*.png")
            shutil.move(src, queries / robot.name / f"{angle}.png")
    (queries / "R1" / "15.png").write_bytes(b"\x89PNG broken")  # skipped with a warning
    (queries / "R9").mkdir()  # a robot the bank does not know: not a query
    shutil.copy(queries / "R1" / "0.png", queries / "R9" / "0.png")
    csv_path = tmp_path / "rows.csv"
    out = json.loads(
        run("bank", "eval", str(demo_bank_file), str(queries), "--json", "--csv", str(csv_path))
    )
    assert out["queries"] == 32 and out["bank_images"] == 32
    assert out["single_view"]["type_accuracy"] >= 0.9
    assert out["tracking"]["accuracy"] >= 0.95
    assert out["tracking"]["accuracy"] >= out["single_view"]["view_accuracy"]
    assert out["timing"]["query_ms_median"] > 0
    rows = csv_path.read_text().splitlines()
    assert len(rows) == 33 and rows[0].startswith("source,robot_true,angle_deg")
    assert any("skipping" in r.getMessage() and "15.png" in r.getMessage() for r in caplog.records)


def test_bad_inputs_are_named(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, demo_bank_file: Path, demo_bank_src: Path
) -> None:
    bank, image = str(demo_bank_file), str(demo_bank_src / "R1" / "0.png")
    code, err = fail(capsys, "bank", "build", str(tmp_path), "-o", str(tmp_path / "x.bank"))
    assert code == 3 and "no image under" in err and "Hint:" in err
    code, err = fail(
        capsys,
        "bank",
        "build",
        str(demo_bank_src),
        "--angles",
        "-45:315:45",
        "-o",
        str(tmp_path / "x.bank"),
    )
    assert code == 2 and "outside 0..360" in err
    code, err = fail(capsys, "bank", "query", bank, image, "--threshold", "0.5")
    assert code == 2 and "below 1" in err
    code, err = fail(capsys, "bank", "track", bank, image, "--step-deg", "30")
    assert code == 2 and "multiple of 45" in err
    (tmp_path / "cut.bank").write_bytes(demo_bank_file.read_bytes()[:1000])
    code, err = fail(capsys, "bank", "info", str(tmp_path / "cut.bank"))
    assert code == 3 and "cut.bank" in err and "rebuild" in err
    (tmp_path / "bad.png").write_bytes(b"not a png")
    code, err = fail(capsys, "bank", "query", bank, str(tmp_path / "bad.png"))
    assert code == 3 and "bad.png is not a readable image" in err
    assert not (tmp_path / "x.bank").exists(), "nothing half-written"
    code, err = fail(capsys, "bank", "query", bank, str(tmp_path / "missing.png"))
    assert code == 3 and "missing.png does not exist" in err and "WARN" not in err
    code, err = fail(capsys, "bank", "info", str(demo_bank_src))
    assert code == 3 and "is a folder, not a bank file" in err
    code, err = fail(capsys, "bank", "info", image)
    assert code == 3 and "0.png is not a tropha bank: it is a PNG image" in err
    assert "pickle" not in err
    camera = tmp_path / "camera.yaml"
    camera.write_text("%YAML:1.0\n---\nimage_width: 640\n")
    code, err = fail(capsys, "bank", "build", str(demo_bank_src), "-o", str(camera))
    assert code == 3 and "exists and is a YAML file (a camera file?)" in err, err
    assert camera.read_text().startswith("%YAML"), "the camera file is kept"


def test_bad_option_values_are_named(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, demo_bank_file: Path, demo_bank_src: Path
) -> None:
    bank, image = str(demo_bank_file), str(demo_bank_src / "R1" / "0.png")
    for option, value, message in [
        ("--threshold", "nan", "--threshold nan is not a number"),
        ("--step-deg", "inf", "not a whole number of bank viewpoints"),
        ("--motion-error-deg", "nan", "not a non-negative number"),
        ("--motion-error-deg", "-1", "not a non-negative number"),
    ]:
        code, err = fail(capsys, "bank", "track", bank, image, option, value)
        assert code == 2 and message in err and "Hint:" in err, (option, value, err)
    src = str(demo_bank_src)
    code, err = fail(
        capsys, "bank", "build", src, "--angles", "0:360:1e-9", "-o", str(tmp_path / "x.bank")
    )
    assert code == 2 and "at most 100000" in err
    code, err = fail(
        capsys, "bank", "build", src, "--angles", "0:inf:45", "-o", str(tmp_path / "x.bank")
    )
    assert code == 2 and "is not a range" in err
    code, err = fail(capsys, "bank", "build", src, "-o", str(tmp_path))
    assert code == 2 and "is a folder" in err
    (tmp_path / "rows").mkdir()
    code, err = fail(
        capsys, "bank", "eval", bank, src, "--max-steps", "1", "--csv", str(tmp_path / "rows")
    )
    assert code == 2 and "--csv" in err and "is a folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rows"], "no temporary file left behind"


def test_track_skips_an_unreadable_image_and_bridges_its_move(
    capsys: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture,
    tmp_path: Path,
    demo_bank_file: Path,
    sequence: list[Path],
) -> None:
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"\x89PNG broken")
    images = [broken, *sequence[1:]]
    out = json.loads(run("bank", "track", str(demo_bank_file), *map(str, images), "--json"))
    assert [s["step"] for s in out["steps"]] == [2, 3]
    assert out["steps"][0]["image"] == str(sequence[1])
    table = run("bank", "track", str(demo_bank_file), *map(str, images))
    step = out["accepted_at_step"]
    assert step is not None
    view = next(s["view_deg"] for s in out["steps"] if s["step"] == step)
    assert f"Accepted at step {step}: R1 seen from {view:g} deg (continuous estimate" in table
    code, err = fail(capsys, "bank", "track", str(demo_bank_file), str(broken))
    assert code == 3 and "none of the images" in err
    assert any(
        "skipping" in r.getMessage() and "broken.png" in r.getMessage() for r in caplog.records
    )


def test_build_skips_corrupt_images_and_rejects_featureless_ones(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    demo_bank_src: Path,
    caplog: pytest.LogCaptureFixture,
) -> None:
    src = tmp_path / "src"
    shutil.copytree(demo_bank_src / "R4", src / "R4")
    (src / "R4" / "45.png").write_bytes(b"\x89PNG broken")
    run("bank", "build", str(src), "-o", str(tmp_path / "ok.bank"))
    assert any(
        "45.png" in r.getMessage() and "not a readable image" in r.getMessage()
        for r in caplog.records
    )
    cv2.imwrite(str(src / "R4" / "45.png"), np.full((240, 320, 3), 90, np.uint8))
    code, err = fail(capsys, "bank", "build", str(src), "-o", str(tmp_path / "no.bank"))
    assert code == 3 and "45.png has only 0 features" in err and "--min-features" in err
    assert not (tmp_path / "no.bank").exists()


def test_demo_camera_is_the_bank_size(demo_bank_file: Path) -> None:
    info = json.loads(run("bank", "info", str(demo_bank_file), "--json"))
    assert tuple(info["image_size"]) == DEMO_CAMERA.image_size


def test_orb_bank_uses_binary_matching(tmp_path: Path, demo_bank_src: Path) -> None:
    bank = tmp_path / "orb.bank"
    run(
        "bank",
        "build",
        str(demo_bank_src),
        "--detector",
        "orb",
        "--max-features",
        "400",
        "-o",
        str(bank),
    )
    info = json.loads(run("bank", "info", str(bank), "--json"))
    assert info["detector"]["name"] == "orb"
    assert all(c <= 400 for r in info["robots"] for c in r["features"])
    for flag in ([], ["--exhaustive"]):
        out = json.loads(
            run("bank", "query", str(bank), str(demo_bank_src / "R4" / "135.png"), "--json", *flag)
        )
        assert (out["top"][0]["robot"], out["top"][0]["view_deg"]) == ("R4", 135)


def test_verbose_logs_and_debug_shows_the_traceback(demo_bank_file: Path, tmp_path: Path) -> None:
    def tropha_cli(*args: str) -> subprocess.CompletedProcess[str]:
        command = [sys.executable, "-m", "tropha_cli", *args]
        return subprocess.run(command, capture_output=True, text=True, check=False)

    quiet = tropha_cli("bank", "info", str(demo_bank_file))
    assert quiet.returncode == 0 and "INFO" not in quiet.stderr
    verbose = tropha_cli("-v", "bank", "info", str(demo_bank_file))
    assert "INFO tropha_cli.bank.store: loaded" in verbose.stderr and "32 images" in verbose.stderr
    missing = str(tmp_path / "missing.bank")
    plain = tropha_cli("bank", "info", missing)
    assert plain.returncode == 3 and "Traceback" not in plain.stderr and "Error:" in plain.stderr
    debug = tropha_cli("--debug", "bank", "info", missing)
    assert debug.returncode != 0 and "Traceback" in debug.stderr and "DataError" in debug.stderr


def test_an_unwritable_csv_is_an_error_naming_it(
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
    demo_bank_file: Path,
    demo_bank_src: Path,
) -> None:
    import contextlib

    import tropha_cli.atomic

    @contextlib.contextmanager
    def full_disk(path: Path, mode: str):
        raise OSError(28, "No space left on device")
        yield  # pragma: no cover

    monkeypatch.setattr(tropha_cli.atomic, "_replacing", full_disk)
    csv_path = str(tmp_path / "rows.csv")
    args = ["bank", "eval", str(demo_bank_file), str(demo_bank_src), "--max-steps", "1"]
    code, err = fail(capsys, *args, "--include-bank-images", "--csv", csv_path)
    assert code == 3 and f"cannot write --csv {csv_path}: No space left on device" in err


def test_an_unwritable_output_is_refused_before_any_feature_is_extracted(
    demo_bank_src: Path,
    demo_bank_file: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import tropha_cli.bank.build
    import tropha_cli.bank.evaluate

    def no_work(*args: object, **kwargs: object) -> None:
        raise AssertionError("the work started before the output path was checked")

    monkeypatch.setattr(tropha_cli.bank.build, "build_bank", no_work)
    monkeypatch.setattr(tropha_cli.bank.evaluate, "evaluate", no_work)
    (tmp_path / "file").write_text("a file where a folder should be")
    target = tmp_path / "file" / "x.bank"
    code, err = fail(capsys, "bank", "build", str(demo_bank_src), "-o", str(target))
    assert code == 3 and f"cannot write bank file {target}" in err and "writable folder" in err
    csv_path = tmp_path / "file" / "rows.csv"
    args = ["bank", "eval", str(demo_bank_file), str(demo_bank_src), "--csv", str(csv_path)]
    code, err = fail(capsys, *args)
    assert code == 3 and f"cannot write --csv {csv_path}" in err


def test_eval_leaves_out_the_bank_images_unless_asked(
    capsys: pytest.CaptureFixture[str], demo_bank_file: Path, demo_bank_src: Path, tmp_path: Path
) -> None:
    bank, src = str(demo_bank_file), str(demo_bank_src)
    code, err = fail(capsys, "bank", "eval", bank, src, "--max-steps", "1")
    assert code == 3 and "every query under" in err and "--include-bank-images" in err
    out = json.loads(
        run("bank", "eval", bank, src, "--max-steps", "1", "--include-bank-images", "--json")
    )
    assert (out["queries"], out["excluded_bank_images"]) == (32, 0)
    assert out["single_view"]["type_accuracy"] == 1.0  # the bank recognising itself
    assert out["single_view"]["view_error_deg_p95"] < 5.0
    # A link to a bank image is the same file; a copy in another folder is another source.
    mixed = tmp_path / "mixed"
    (mixed / "R4").mkdir(parents=True)
    (mixed / "R4" / "0.png").symlink_to(demo_bank_src / "R4" / "0.png")
    shutil.copy(demo_bank_src / "R4" / "45.png", mixed / "R4" / "45.png")
    (view,) = write_sequence(tmp_path / "seq", demo_robots()[3], 100.0, 0.0, 1)
    shutil.copy(view, mixed / "R4" / "100.png")
    out = json.loads(run("bank", "eval", bank, str(mixed), "--max-steps", "1", "--json"))
    assert (out["queries"], out["excluded_bank_images"]) == (2, 1)


def test_track_between_bank_views_reports_a_continuous_viewpoint(
    demo_bank_file: Path, tmp_path: Path
) -> None:
    """R4 seen from 20, 65, 110 degrees: the nearest bank views are 20 degrees off."""
    views = write_sequence(tmp_path, demo_robots()[3], 20.0, 45.0, 3)
    out = json.loads(run("bank", "track", str(demo_bank_file), *map(str, views), "--json"))
    errors = [abs(s["view_est_deg"] - (20.0 + 45.0 * (s["step"] - 1))) for s in out["steps"]]
    assert out["final"]["robot"] == "R4"
    assert max(errors) < 10.0, errors
    assert out["steps"][0]["view_spread_deg"] is None  # one image cannot disagree with itself
    later = out["steps"][1:]
    assert all(s["view_spread_deg"] < 6.0 and s["view_settled"] for s in later), later


def test_track_says_when_the_images_disagree_on_the_viewpoint(
    demo_bank_file: Path, tmp_path: Path
) -> None:
    """Views really 15 degrees apart, told as 45: each image puts the camera somewhere else."""
    views = write_sequence(tmp_path, demo_robots()[3], 10.0, 15.0, 3)
    args = ("bank", "track", str(demo_bank_file), *map(str, views), "--step-deg", "45")
    out = json.loads(run(*args, "--json"))
    # The type and bank view are clear at the second image; the viewpoint never settles, so the
    # last image accepts it, and says so.
    assert out["steps"][1]["degree_of_belief"] >= 1.8 and not out["steps"][1]["accepted"]
    assert out["accepted_at_step"] == 3
    assert out["final"]["view_spread_deg"] > 10.0 and not out["final"]["view_settled"]
    assert "The viewpoint is not settled: the images disagree by" in run(*args)
    assert json.loads(run(*args, "--no-settle", "--json"))["accepted_at_step"] == 2


def test_the_cli_defaults_are_the_measured_constants() -> None:
    """The options spell their defaults out (importing the filter at start-up costs a second)."""
    from tropha_cli.cli.bank import bank
    from tropha_cli.estimate.grid_filter import MIN_VIEWS, SIDE_ODDS
    from tropha_cli.estimate.viewpoint import VIEW_SETTLED_DEG

    for name in ("track", "eval"):
        params = {p.name: p for p in bank.commands[name].params}
        assert params["min_views"].default == MIN_VIEWS
        assert params["min_side_odds"].default == SIDE_ODDS
        help_text = getattr(params["settle_views"], "help", "") or ""
        assert f"within {VIEW_SETTLED_DEG:g} deg" in help_text
