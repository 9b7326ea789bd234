"""``tropha marker pose`` on rendered images; its clean no-marker result and its errors."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner
from dock_images import write_blank, write_camera, write_view

from tropha_cli.cli import main, tropha
from tropha_cli.cli.marker import SYMMETRIC_WARNING, part_of_board_warning
from tropha_cli.geometry.transforms import Pose2D, rotation_angle_rad
from tropha_cli.vision.boards import ChessboardSpec
from tropha_cli.vision.camera import CameraModel
from tropha_cli.vision.marker import timed_out_hint

# A camera of the size of Bouguet's calib_example images; detection needs no more than that.
BOUGUET_SIZE_CAMERA = CameraModel.from_fov(640, 480, 657.5)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("marker")
    truth = write_view(root / "view.png", Pose2D(-0.1, 0.05, 0.1))
    write_blank(root / "blank.png")
    return {"root": root, "truth": truth, "camera": write_camera(root / "camera.yaml")}


def pose_args(files: dict, image: str, *extra: str) -> list[str]:
    return [
        "marker",
        "pose",
        str(files["root"] / image),
        "--camera-file",
        str(files["camera"]),
        *extra,
    ]


def test_json_pose_matches_the_rendered_truth(files: dict) -> None:
    args = pose_args(files, "view.png", "--marker", "chessboard:7x6:30", "--json")
    result = CliRunner().invoke(tropha, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["found"] is True and out["ambiguous"] is False
    truth = files["truth"]
    np.testing.assert_allclose(out["translation_mm"], truth[:3, 3] * 1000, atol=2.0)
    rotation = np.array(out["rotation"])
    assert rotation.shape == (3, 3)
    assert np.degrees(rotation_angle_rad(rotation.T @ truth[:3, :3])) < 0.5
    assert 0 < out["reprojection_px"] < 0.5


def test_ros_camera_file_gives_the_same_pose(files: dict) -> None:
    ros = write_camera(files["root"] / "camera_ros.yaml", file_format="ros")
    assert "distortion_model" in ros.read_text()
    poses = []
    for camera in (files["camera"], ros):
        args = ["marker", "pose", str(files["root"] / "view.png"), "--camera-file", str(camera)]
        result = CliRunner().invoke(
            tropha, [*args, "--marker", "chessboard:7x6:30", "--json"], catch_exceptions=False
        )
        assert result.exit_code == 0, result.output
        poses.append(json.loads(result.output)["translation_mm"])
    np.testing.assert_allclose(poses[1], poses[0], atol=1e-6)


def test_table_output(files: dict) -> None:
    result = CliRunner().invoke(
        tropha, pose_args(files, "view.png", "--marker", "chessboard:7x6:30")
    )
    assert result.exit_code == 0
    assert "translation" in result.output and "unambiguous" in result.output


def test_symmetric_board_warns(files: dict) -> None:
    result = CliRunner().invoke(
        tropha, pose_args(files, "blank.png", "--marker", "chessboard:8x6:30")
    )
    assert result.exit_code == 0 and "180 degrees" in result.output  # stderr is mixed in


def test_no_marker_is_found_false_and_exit_0(files: dict) -> None:
    args = pose_args(files, "blank.png", "--marker", "chessboard:7x6:30", "--json")
    result = CliRunner().invoke(tropha, args, catch_exceptions=False)
    assert result.exit_code == 0
    assert json.loads(result.output) == {"found": False, "timed_out": False}
    text = CliRunner().invoke(
        tropha, pose_args(files, "blank.png", "--marker", "chessboard:7x6:30")
    )
    assert "no chessboard 7x6" in text.output and "cut short" not in text.output


def miss_with_the_quick_detector(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the quick quad detector miss, as on Bouguet's Image1: only the slower stage finds it."""
    monkeypatch.setattr(cv2, "findChessboardCorners", lambda *a, **k: (False, None))


def test_an_image_file_gets_the_image_budget(files: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    miss_with_the_quick_detector(monkeypatch)
    args = pose_args(files, "view.png", "--marker", "chessboard:7x6:30", "--json")
    result = CliRunner().invoke(tropha, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["found"] is True  # the default budget is an image file's


def test_a_search_cut_short_says_so_and_how_to_fix_it(
    files: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    miss_with_the_quick_detector(monkeypatch)
    args = pose_args(files, "view.png", "--marker", "chessboard:7x6:30", "--timeout-ms", "80")
    result = CliRunner().invoke(tropha, [*args, "--json"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["found"] is False and out["timed_out"] is True and out["timeout_ms"] == 80
    assert "e.g. --timeout-ms 2000;" in out["hint"]  # 4 x 80 ms, but at least an image's 2 s
    assert "e.g. --timeout-ms 60000;" in timed_out_hint(30_000)  # not beyond what it takes
    text = CliRunner().invoke(tropha, args, catch_exceptions=False)
    assert text.exit_code == 0
    assert "within the 80 ms budget (search cut short)" in text.output
    assert "Hint: raise --timeout-ms" in text.output  # stderr is mixed in


@pytest.mark.realdata
def test_bouguets_image1_is_found_with_the_default_budget(real_data: Path, tmp_path: Path) -> None:
    # Issue 9, section 3: with 80 ms this image printed "no chessboard found".
    camera = write_camera(tmp_path / "bouguet.yaml", BOUGUET_SIZE_CAMERA)
    image = real_data / "calib" / "bouguet" / "Image1.tif"
    args = ["marker", "pose", str(image), "--camera-file", str(camera)]
    args += ["--marker", "chessboard:13x12:30", "--json"]
    found = json.loads(CliRunner().invoke(tropha, args, catch_exceptions=False).output)
    assert found["found"] is True and found["points"] == 13 * 12
    short = CliRunner().invoke(tropha, [*args, "--timeout-ms", "80"], catch_exceptions=False)
    assert json.loads(short.output)["timed_out"] is True


def test_a_board_of_another_size_is_named(files: dict) -> None:
    """The rendered board has 7 x 6 inner corners. Asked for 6 x 6, the part-of-a-board guard
    refuses the part (a clean margin) and the result names the board's size; a pose found from
    such a part (real photos let some through) would carry a warning."""
    part = CliRunner().invoke(
        tropha, pose_args(files, "view.png", "--marker", "chessboard:6x6:30", "--json"),
        catch_exceptions=False,
    )  # fmt: skip
    out = json.loads(part.stdout)
    assert out["found"] is False and out["warnings"] == [SYMMETRIC_WARNING]  # 6 x 6: even x even
    # A square spec says nothing of the board's orientation: either way round is its size.
    assert re.search(r"a (7x6|6x7) board is in the image: --marker chessboard:\1:30", out["hint"])
    gray = cv2.imread(str(files["root"] / "view.png"), cv2.IMREAD_GRAYSCALE)
    warning = part_of_board_warning(gray, ChessboardSpec(6, 6, 0.03))
    assert warning and "a 7x6 grid is in the image too" in warning
    assert part_of_board_warning(gray, ChessboardSpec(7, 6, 0.03)) is None
    whole = CliRunner().invoke(
        tropha, pose_args(files, "view.png", "--marker", "chessboard:7x6:30", "--json"),
        catch_exceptions=False,
    )  # fmt: skip
    whole_out = json.loads(whole.stdout)
    assert whole_out["found"] is True and "warnings" not in whole_out and "hint" not in whole_out


@pytest.mark.realdata
def test_real_boards_of_another_size_are_named(real_data: Path, tmp_path: Path) -> None:
    camera = write_camera(tmp_path / "cam.yaml", BOUGUET_SIZE_CAMERA)

    def pose_json(image: Path, marker: str) -> dict:
        args = ["marker", "pose", str(image), "--camera-file", str(camera), "--marker", marker]
        return json.loads(CliRunner().invoke(tropha, [*args, "--json"]).stdout)

    # Squares counted instead of inner corners on Bouguet's 13 x 12 board: not found, named.
    bouguet = pose_json(real_data / "calib" / "bouguet" / "Image1.tif", "chessboard:14x13:30")
    assert bouguet["found"] is False and bouguet["timed_out"] is False
    assert "a 13x12 board is in the image: --marker chessboard:13x12:30" in bouguet["hint"]
    # One column short on OpenCV's 9 x 6 left01.jpg: the part-of-a-board guard lets it through.
    left01 = real_data / "calib" / "opencv_samples" / "left01.jpg"
    # 8 x 6 is also even x even: its pose can flip by 180 degrees, the first warning.
    flip, part = pose_json(left01, "chessboard:8x6:25")["warnings"]
    assert "turned by 180 degrees" in flip and "a 9x6 grid is in the image too" in part
    assert "warnings" not in pose_json(left01, "chessboard:9x6:25")


@pytest.mark.parametrize(
    "marker, code, words",
    [
        ("chessboard:7x6", 2, "--marker 'chessboard:7x6' does not parse"),
        ("chessboard:7x6:0", 2, "positive"),
        ("apriltag:36h11:9999:50", 2, "outside"),
    ],
)
def test_bad_marker_spec(
    files: dict, capsys: pytest.CaptureFixture[str], marker: str, code: int, words: str
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(pose_args(files, "view.png", "--marker", marker))
    assert exit_info.value.code == code
    err = capsys.readouterr().err
    assert words in err and "Hint:" in err and "Traceback" not in err


def test_missing_camera_file_and_image(
    files: dict, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(
            [
                "marker",
                "pose",
                str(files["root"] / "view.png"),
                "--camera-file",
                str(tmp_path / "no.yaml"),
                "--marker",
                "chessboard:7x6:30",
            ]
        )
    assert exit_info.value.code == 3
    assert "no.yaml" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(pose_args(files, "missing.png", "--marker", "chessboard:7x6:30"))
    assert exit_info.value.code == 3
    assert "missing.png does not exist" in capsys.readouterr().err


def test_image_of_another_size(files: dict, capsys: pytest.CaptureFixture[str]) -> None:
    write_blank(files["root"] / "big.png", (800, 600))
    with pytest.raises(SystemExit) as exit_info:
        main(pose_args(files, "big.png", "--marker", "chessboard:7x6:30"))
    assert exit_info.value.code == 3
    assert "800x600" in capsys.readouterr().err
