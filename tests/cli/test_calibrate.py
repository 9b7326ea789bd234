"""``tropha calibrate`` end to end on drawn board images: output files, statuses, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from tropha_cli.cli import main, tropha
from tropha_cli.vision.boards import CharucoSpec
from tropha_cli.vision.camera_file import load_camera_file

SIZE = (640, 480)
TRUE_K = np.array([[610.0, 0.0, 318.0], [0.0, 610.0, 242.0], [0.0, 0.0, 1.0]])
COLS, ROWS, SQUARE_MM = 9, 6, 25.0
PX_PER_M = 2000.0  # flat board texture: 50 px per 25 mm square


def board_texture(cols=COLS, rows=ROWS):
    """A chessboard of (cols+1) x (rows+1) squares with one square of white margin."""
    sq = int(SQUARE_MM / 1000 * PX_PER_M)
    img = np.full(((rows + 3) * sq, (cols + 3) * sq), 255, np.uint8)
    for i in range(rows + 1):
        for j in range(cols + 1):
            if (i + j) % 2 == 0:
                img[(i + 1) * sq : (i + 2) * sq, (j + 1) * sq : (j + 2) * sq] = 0
    return img, sq


def view_image(texture, origin_px, rvec, tvec):
    """The texture seen by the pinhole camera TRUE_K at pose (rvec, tvec) of the board plane."""
    rot, _ = cv2.Rodrigues(np.asarray(rvec, np.float64))
    # texture pixel (u, v) -> board metres -> image: H = K [r1 r2 t] A.
    a = np.array(
        [
            [1 / PX_PER_M, 0, -origin_px / PX_PER_M],
            [0, 1 / PX_PER_M, -origin_px / PX_PER_M],
            [0, 0, 1],
        ]
    )
    h = TRUE_K @ np.column_stack([rot[:, 0], rot[:, 1], tvec]) @ a
    image = cv2.warpPerspective(texture, h, SIZE, flags=cv2.INTER_AREA, borderValue=200)
    return cv2.GaussianBlur(image, (0, 0), 0.8)


POSES = [
    ((0.3, -0.4, 0.1), (-0.12, -0.08, 0.55)),
    ((-0.35, 0.3, -0.05), (-0.05, -0.05, 0.5)),
    ((0.1, 0.5, 0.2), (-0.15, -0.02, 0.6)),
    ((-0.4, -0.3, 0.0), (-0.08, -0.1, 0.5)),
    ((0.45, 0.1, -0.2), (-0.1, -0.06, 0.45)),
    ((0.0, -0.5, 0.3), (-0.02, -0.08, 0.6)),
    ((0.25, 0.35, 0.05), (-0.16, -0.1, 0.65)),
    ((-0.2, -0.45, -0.1), (-0.1, 0.0, 0.55)),
]


@pytest.fixture(scope="module")
def board_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("boards")
    texture, sq = board_texture()
    origin = 2 * sq - 0.5  # the first inner corner's texel edge
    for i, (rvec, tvec) in enumerate(POSES):
        cv2.imwrite(str(folder / f"view{i}.png"), view_image(texture, origin, rvec, tvec))
    cv2.imwrite(str(folder / "empty.png"), np.full((SIZE[1], SIZE[0]), 128, np.uint8))
    return folder


def board_images(folder: Path) -> list[str]:
    return sorted(str(p) for p in folder.glob("view*.png"))


def run_cli(args, capsys) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as info:
        main(args)
    out, err = capsys.readouterr()
    return int(info.value.code or 0), out, err


BOARD_ARGS = ["--cols", str(COLS), "--rows", str(ROWS), "--square-mm", str(SQUARE_MM)]


def test_help_lists_the_options():
    result = CliRunner().invoke(tropha, ["calibrate", "--help"], catch_exceptions=False)
    assert result.exit_code == 0
    for option in (
        "--video",
        "--camera",
        "--board",
        "--cols",
        "--format",
        "--report",
        "--model",
        "INNER",
    ):
        assert option in result.output


def test_top_level_help_does_not_import_opencv():
    code = "import sys; from tropha_cli.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\nprint('cv2' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip().splitlines()[-1] == "False"


def test_calibrates_and_writes_opencv_file_and_report(board_dir, tmp_path):
    out_file = tmp_path / "camera.yaml"
    report = tmp_path / "report"
    args = ["calibrate", *board_images(board_dir), str(board_dir / "empty.png"), *BOARD_ARGS]
    args += ["-o", str(out_file), "--report", str(report), "--json"]
    result = CliRunner().invoke(tropha, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    statuses = {Path(v["name"]).name: v["status"] for v in data["views"]}
    assert statuses["empty.png"] == "no board"
    assert sum(s == "used" for s in statuses.values()) >= 7
    assert data["rms_px"] < 0.3
    assert data["std"]["fx"] > 0
    camera = load_camera_file(out_file)
    assert camera.extras["format"] == "opencv"
    assert abs(camera.fx - TRUE_K[0, 0]) / TRUE_K[0, 0] < 0.01
    assert abs(camera.cx - TRUE_K[0, 2]) < 5
    assert camera.rms_px == pytest.approx(data["rms_px"])
    assert len(np.ravel(camera.extras["per_view_reprojection_errors"])) == len(
        camera.extras["views"]
    )
    for name in ("per_view_error.png", "residuals.png", "coverage.png"):
        image = cv2.imread(str(report / name))
        assert image is not None and image.shape[0] > 100
    assert any("views used" in w for w in data["warnings"])  # 8 views < the recommended 10


def test_ros_format_and_human_table(board_dir, tmp_path):
    out_file = tmp_path / "ost.yaml"
    args = [
        "calibrate",
        *board_images(board_dir),
        *BOARD_ARGS,
        "-o",
        str(out_file),
        "--format",
        "ros",
        "--model",
        "4",
    ]
    result = CliRunner().invoke(tropha, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert "RMS reprojection error" in result.stdout and "view0.png" in result.stdout
    text = out_file.read_text()
    assert "distortion_model: plumb_bob" in text and "projection_matrix:" in text
    camera = load_camera_file(out_file)
    assert camera.extras["format"] == "ros"
    assert camera.dist_coeffs[4] == 0.0  # model 4 keeps k3 at zero


def test_no_board_anywhere_lists_files_and_explains_inner_corners(board_dir, capsys):
    code, _, err = run_cli(["calibrate", str(board_dir / "empty.png"), *BOARD_ARGS], capsys)
    assert code == 3
    assert "empty.png" in err and "INNER corners" in err
    assert "Traceback" not in err


def test_squares_counted_instead_of_inner_corners(board_dir, capsys):
    args = [
        "calibrate",
        *board_images(board_dir)[:3],
        "--cols",
        "10",
        "--rows",
        "7",
        "--square-mm",
        "25",
    ]
    code, _, err = run_cli(args, capsys)
    assert code == 3
    assert "--cols 9 --rows 6" in err
    assert "INNER corners" in err


def test_images_of_different_sizes(board_dir, tmp_path, capsys):
    big = tmp_path / "big.png"
    cv2.imwrite(str(big), cv2.resize(cv2.imread(board_images(board_dir)[0]), (800, 600)))
    code, _, err = run_cli(
        ["calibrate", *board_images(board_dir)[1:], str(big), *BOARD_ARGS], capsys
    )
    assert code == 3
    assert "different sizes" in err and "big.png" in err and "800x600" in err


def test_fewer_than_three_usable_views(board_dir, capsys):
    args = ["calibrate", *board_images(board_dir)[:2], str(board_dir / "empty.png"), *BOARD_ARGS]
    code, _, err = run_cli(args, capsys)
    assert code == 3
    assert "only 2 usable" in err and "at least 3" in err
    assert "no board found in empty.png" in err


def test_unreadable_image(tmp_path, capsys):
    fake = tmp_path / "notes.png"
    fake.write_text("not an image")
    code, _, err = run_cli(["calibrate", str(fake), *BOARD_ARGS], capsys)
    assert code == 3 and "notes.png" in err and "cannot be read" in err


@pytest.mark.parametrize(
    "extra",
    [[], ["--video", "a.mp4", "x.png"]],
)
def test_exactly_one_source(extra, capsys):
    code, _, err = run_cli(["calibrate", *extra, *BOARD_ARGS], capsys)
    assert code == 2 and "exactly one source" in err


def test_charuco_needs_marker_size(board_dir, capsys):
    args = [
        "calibrate",
        str(board_dir / "empty.png"),
        "--board",
        "charuco",
        "--cols",
        "7",
        "--rows",
        "5",
        "--square-mm",
        "40",
    ]
    code, _, err = run_cli(args, capsys)
    assert code == 2 and "--marker-mm" in err


def test_video_keeps_distinct_views(board_dir, tmp_path):
    video = tmp_path / "board.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, SIZE)
    assert writer.isOpened()
    for path in board_images(board_dir):
        frame = cv2.cvtColor(cv2.imread(path, cv2.IMREAD_GRAYSCALE), cv2.COLOR_GRAY2BGR)
        for _ in range(3):  # each view three times: the repeats must be dropped as similar
            writer.write(frame)
    writer.release()
    args = ["calibrate", "--video", str(video), *BOARD_ARGS, "--frames", "30", "--json"]
    result = CliRunner().invoke(tropha, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert 6 <= len(data["views"]) <= len(POSES)
    assert abs(data["fx"] - TRUE_K[0, 0]) / TRUE_K[0, 0] < 0.02


def test_charuco_board(tmp_path):
    spec = CharucoSpec(7, 5, 0.04, 0.03, "DICT_4X4_50")
    sq = 60
    texture = spec.board.generateImage((7 * sq + 2 * sq, 5 * sq + 2 * sq), marginSize=sq)
    ppm = sq / 0.04
    paths = []
    for i, (rvec, tvec) in enumerate(POSES):
        rot, _ = cv2.Rodrigues(np.asarray(rvec, np.float64))
        a = np.array([[1 / ppm, 0, -(sq - 0.5) / ppm], [0, 1 / ppm, -(sq - 0.5) / ppm], [0, 0, 1]])
        h = TRUE_K @ np.column_stack([rot[:, 0], rot[:, 1], np.asarray(tvec) * 1.6]) @ a
        image = cv2.GaussianBlur(
            cv2.warpPerspective(texture, h, SIZE, flags=cv2.INTER_AREA, borderValue=200),
            (0, 0),
            0.7,
        )
        paths.append(tmp_path / f"c{i}.png")
        cv2.imwrite(str(paths[-1]), image)
    args = ["calibrate", *map(str, paths), "--board", "charuco", "--cols", "7", "--rows", "5"]
    args += ["--square-mm", "40", "--marker-mm", "30", "--dictionary", "4x4_50", "--json"]
    result = CliRunner().invoke(tropha, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert sum(v["status"] == "used" for v in data["views"]) >= 6
    assert abs(data["fx"] - TRUE_K[0, 0]) / TRUE_K[0, 0] < 0.02


class FakeCapture:
    """Stands in for cv2.VideoCapture(N): the board images, each twice, then more of the last."""

    frames: list[np.ndarray] = []
    released = False

    def __init__(self, index):
        self.index = index
        self.position = 0

    def isOpened(self):  # noqa: N802 - the OpenCV name
        return self.index == 0

    def read(self):
        frame = self.frames[min(self.position // 2, len(self.frames) - 1)]
        self.position += 1
        return True, frame

    def release(self):
        FakeCapture.released = True


def test_live_camera_stops_after_enough_views(board_dir, monkeypatch):
    FakeCapture.frames = [cv2.imread(p) for p in board_images(board_dir)]
    FakeCapture.released = False
    monkeypatch.setattr(cv2, "VideoCapture", FakeCapture)
    args = ["calibrate", "--camera", "0", "--frames", "5", *BOARD_ARGS, "--json"]
    result = CliRunner().invoke(tropha, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert len(data["views"]) == 5
    assert FakeCapture.released  # the camera is released when enough views are kept


def test_live_camera_that_does_not_open(monkeypatch, capsys):
    monkeypatch.setattr(cv2, "VideoCapture", FakeCapture)
    code, _, err = run_cli(["calibrate", "--camera", "3", *BOARD_ARGS], capsys)
    assert code == 4 and "camera 3 cannot be opened" in err


def test_unwritable_report_folder(board_dir, tmp_path, capsys):
    blocker = tmp_path / "report"
    blocker.write_text("a file, not a folder")
    args = ["calibrate", *board_images(board_dir), *BOARD_ARGS, "--report", str(blocker / "sub")]
    code, _, err = run_cli(args, capsys)
    assert code == 3 and "cannot write the report" in err and "Traceback" not in err


def test_unwritable_output_is_refused_before_detection(board_dir, tmp_path, capsys, monkeypatch):
    def no_search(*args, **kwargs):
        raise AssertionError("the boards were searched before the output was checked")

    monkeypatch.setattr("tropha_cli.vision.boards.search_board", no_search)
    blocker = tmp_path / "blocker"
    blocker.write_text("a file, not a folder")
    args = ["calibrate", *board_images(board_dir), *BOARD_ARGS, "-o", str(blocker / "cam.yaml")]
    code, _, err = run_cli(args, capsys)
    assert code == 3 and "cannot write camera file" in err and "Hint: give -o" in err


@pytest.mark.realdata
def test_one_count_off_suggests_the_whole_board(real_data, capsys):
    # Issue 9: --cols 9 --rows 7 on OpenCV's 9x6 photos suggested --cols 8 --rows 6, a part.
    folder = real_data / "calib" / "opencv_samples"
    images = [str(folder / f"left0{i}.jpg") for i in (1, 2, 3)]
    args = ["calibrate", *images, "--cols", "9", "--rows", "7", "--square-mm", "25"]
    code, _, err = run_cli(args, capsys)
    assert code == 3
    assert "a 9x6 board was found in left01.jpg" in err and "use --cols 9 --rows 6" in err
