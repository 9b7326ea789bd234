"""``tropha dock train`` / ``offset`` on rendered images, the bare group, and bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import pytest
from click.testing import CliRunner
from dock_images import (
    CAMERA,
    MARKER_SPEC,
    MOUNT_TOML,
    write_blank,
    write_camera,
    write_mount,
    write_view,
)

from tropha_cli.cli import main, tropha
from tropha_cli.geometry.motion import MovePlan, dead_reckon
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.vision.camera import CameraModel

START = Pose2D(-0.25, 0.12, math.radians(-20))  # the robot, in the docking frame


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("dock")
    write_view(root / "dock.png", Pose2D(), seed=1)
    write_view(root / "start.png", START, seed=2)
    write_blank(root / "blank.png")
    camera = write_camera(root / "camera.yaml")
    mount = write_mount(root / "mount.toml")
    ref = root / "dock_ref.toml"
    train = ["dock", "train", str(root / "dock.png"), "--camera-file", str(camera)]
    result = CliRunner().invoke(
        tropha,
        [*train, "--marker", MARKER_SPEC, "--mount", str(mount), "-o", str(ref)],
        catch_exceptions=False,
    )
    assert result.exit_code == 0, result.output
    return {"root": root, "camera": camera, "mount": mount, "ref": ref}


def invoke_error(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return int(exit_info.value.code or 0), err


def offset_args(
    files: dict[str, Path], image: str, *extra: str, ref: Path | None = None
) -> list[str]:
    """``tropha dock offset`` on an image of the fixture folder, against the trained reference."""
    return ["dock", "offset", str(files["root"] / image), "--ref", str(ref or files["ref"]), *extra]


def test_train_writes_a_reference(files: dict[str, Path]) -> None:
    text = files["ref"].read_text()
    assert 'marker = "chessboard:7x6:30"' in text and "[camera]" in text and "[mount]" in text


def test_offset_json_recovers_the_start_pose(files: dict[str, Path]) -> None:
    result = CliRunner().invoke(
        tropha, offset_args(files, "start.png", "--json"), catch_exceptions=False
    )
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    truth = START.inverse()  # the docking pose in the start robot's frame
    assert out["x_mm"] == pytest.approx(truth.x_m * 1000, abs=3.0)
    assert out["y_mm"] == pytest.approx(truth.y_m * 1000, abs=3.0)
    assert out["theta_deg"] == pytest.approx(math.degrees(truth.theta_rad), abs=0.5)
    plan = out["plan"]
    reached = dead_reckon(
        Pose2D(),
        MovePlan(
            math.radians(plan["rotate1_deg"]),
            plan["straight_mm"] / 1000,
            math.radians(plan["rotate2_deg"]),
        ),
    )
    # The plan is the alignment loop's first move: to the dock, or to the staging pose 60 mm in
    # front of it on its axis when the direct move would turn much.
    target = Pose2D(out["x_mm"] / 1000, out["y_mm"] / 1000, math.radians(out["theta_deg"]))
    if plan["to"] == "staging":
        target = target.compose(Pose2D(-0.06, 0.0, 0.0))
    assert reached.x_m == pytest.approx(target.x_m, abs=1e-9)
    assert reached.y_m == pytest.approx(target.y_m, abs=1e-9)
    assert plan["straight_mm"] > 0  # forward only unless --allow-reverse


def test_offset_table_and_reverse(files: dict[str, Path]) -> None:
    args = offset_args(files, "start.png")
    result = CliRunner().invoke(tropha, args, catch_exceptions=False)
    assert result.exit_code == 0 and "rotate" in result.output and "drive" in result.output
    rev = CliRunner().invoke(tropha, [*args, "--allow-reverse", "--json"], catch_exceptions=False)
    forward = CliRunner().invoke(tropha, [*args, "--json"], catch_exceptions=False)
    turns = [
        abs(json.loads(r.output)["plan"]["rotate1_deg"])
        + abs(json.loads(r.output)["plan"]["rotate2_deg"])
        for r in (rev, forward)
    ]
    assert turns[0] <= turns[1] + 1e-9


def test_offset_without_marker_is_found_false(files: dict[str, Path]) -> None:
    result = CliRunner().invoke(
        tropha, offset_args(files, "blank.png", "--json"), catch_exceptions=False
    )
    assert result.exit_code == 0
    assert json.loads(result.output) == {"found": False, "timed_out": False}


def miss_with_the_quick_detector(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the quick quad detector miss: only the slower stage, which needs time, finds it."""
    monkeypatch.setattr(cv2, "findChessboardCorners", lambda *a, **k: (False, None))


def test_offset_cut_short_says_so(files: dict[str, Path], monkeypatch: pytest.MonkeyPatch) -> None:
    miss_with_the_quick_detector(monkeypatch)
    args = offset_args(files, "start.png", "--json")
    found = CliRunner().invoke(tropha, args, catch_exceptions=False)
    assert json.loads(found.output)["found"] is True  # an image file's budget by default
    short = CliRunner().invoke(tropha, [*args, "--timeout-ms", "80"], catch_exceptions=False)
    assert short.exit_code == 0
    out = json.loads(short.output)
    assert out["found"] is False and out["timed_out"] is True and "--timeout-ms" in out["hint"]


def test_train_cut_short_blames_the_budget_not_the_marker(
    files: dict[str, Path], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    miss_with_the_quick_detector(monkeypatch)
    args = train_args(files, files["mount"])
    code, err = invoke_error([*args, "--timeout-ms", "80"], capsys)
    assert code == 3 and "dock.png" in err and "80 ms budget" in err
    assert "Hint: raise --timeout-ms" in err and "--marker" not in err
    assert not (files["root"] / "out.toml").exists()
    assert CliRunner().invoke(tropha, args, catch_exceptions=False).exit_code == 0
    (files["root"] / "out.toml").unlink()  # the other tests expect no output there


def test_bare_dock_says_where_to_dock(capsys: pytest.CaptureFixture[str]) -> None:
    code, err = invoke_error(["dock"], capsys)
    assert code == 2
    assert "--sim" in err and "--replay" in err and "--live" in err
    assert "offset" in err and "train" in err


def test_reference_made_with_another_camera(
    files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    other = write_camera(
        files["root"] / "other.yaml", CameraModel.from_fov(640, 480, 700.0, CAMERA.dist_coeffs)
    )
    code, err = invoke_error(offset_args(files, "start.png", "--camera-file", str(other)), capsys)
    assert code == 3
    assert (
        "dock_ref.toml was made with another camera" in err
        and "other.yaml" in err
        and "fx 700.0" in err
    )
    write_blank(files["root"] / "hd.png", (1280, 720))
    code, err = invoke_error(offset_args(files, "hd.png"), capsys)
    assert code == 3 and "another camera" in err and "1280x720" in err
    # The same camera passes the check.
    same = offset_args(files, "start.png", "--camera-file", str(files["camera"]))
    assert CliRunner().invoke(tropha, same, catch_exceptions=False).exit_code == 0


def test_train_and_offset_take_a_ros_camera_file(files: dict[str, Path]) -> None:
    ros = write_camera(files["root"] / "camera_ros.yaml", file_format="ros")
    ref = files["root"] / "ref_ros.toml"
    train = ["dock", "train", str(files["root"] / "dock.png"), "--camera-file", str(ros)]
    train += ["--marker", MARKER_SPEC, "--mount", str(files["mount"]), "-o", str(ref), "--json"]
    result = CliRunner().invoke(tropha, train, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["output"] == str(ref)
    offsets = []
    for reference in (files["ref"], ref):
        # The ROS file's camera is the one that trained the OpenCV-file reference, and back.
        other = files["camera"] if reference == ref else ros
        args = offset_args(files, "start.png", "--camera-file", str(other), "--json", ref=reference)
        result = CliRunner().invoke(tropha, args, catch_exceptions=False)
        assert result.exit_code == 0, result.output
        out = json.loads(result.output)
        offsets.append((out["x_mm"], out["y_mm"], out["theta_deg"]))
    assert offsets[1] == pytest.approx(offsets[0], abs=1e-6)


def train_args(
    files: dict[str, Path], mount: Path, image: str = "dock.png", marker: str = MARKER_SPEC
) -> list[str]:
    return [
        "dock", "train", str(files["root"] / image), "--camera-file", str(files["camera"]),
        "--marker", marker, "--mount", str(mount), "-o", str(files["root"] / "out.toml"),
    ]  # fmt: skip


def test_mount_missing_field(files: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    mount = write_mount(
        files["root"] / "no_pitch.toml", MOUNT_TOML.replace("pitch_deg = 30.0\n", "")
    )
    code, err = invoke_error(train_args(files, mount), capsys)
    assert code == 3 and "no_pitch.toml" in err and "pitch_deg" in err and "Hint:" in err


def test_mount_non_rotation(files: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    text = "[mount]\nx_mm = 0\ny_mm = 0\nz_mm = 0\nrotation = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]\n"
    mount = write_mount(files["root"] / "mirror.toml", text)
    code, err = invoke_error(train_args(files, mount), capsys)
    assert code == 3 and "mirror.toml" in err and "not a rotation matrix" in err


def test_train_without_marker_and_with_bad_spec(
    files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    code, err = invoke_error(train_args(files, files["mount"], image="blank.png"), capsys)
    assert code == 3 and "blank.png" in err and "INNER corners" in err
    assert not (files["root"] / "out.toml").exists()
    code, err = invoke_error(train_args(files, files["mount"], marker="chessboard:7x6:x"), capsys)
    assert code == 2 and "does not parse" in err


def test_train_refuses_an_unwritable_output_before_the_search(
    files: dict[str, Path], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def no_search(*args: object, **kwargs: object) -> None:
        raise AssertionError("the marker was searched before the output was checked")

    monkeypatch.setattr("tropha_cli.dock.procedure.alignment.estimate_marker_pose", no_search)
    args = train_args(files, files["mount"])
    args[args.index("-o") + 1] = str(files["mount"] / "ref.toml")  # under a file
    code, err = invoke_error(args, capsys)
    assert code == 3 and "cannot write dock reference" in err and "Hint: give -o" in err


@pytest.mark.realdata
def test_training_on_a_part_of_the_board_is_warned_about(
    files: dict[str, Path], real_data: Path, tmp_path: Path
) -> None:
    """One column short on OpenCV's 9 x 6 left01.jpg: the part-of-a-board guard lets the 8 x 6
    grid through, and every offset would be measured against a reference one square off."""
    camera = write_camera(tmp_path / "cam.yaml", CameraModel.from_fov(640, 480, 530.0))
    image = real_data / "calib" / "opencv_samples" / "left01.jpg"

    def train(marker: str) -> str:
        args = ["dock", "train", str(image), "--camera-file", str(camera), "--marker", marker]
        args += ["--mount", str(files["mount"]), "-o", str(tmp_path / "ref.toml")]
        result = CliRunner().invoke(tropha, args, catch_exceptions=False)
        assert result.exit_code == 0, result.output
        return result.stderr

    assert "a 9x6 grid is in the image too" in train("chessboard:8x6:25")
    assert "grid is in the image too" not in train("chessboard:9x6:25")
