"""``tropha calibrate``: camera intrinsics from images, a video file or a live camera."""

from __future__ import annotations

import sys
from collections.abc import Generator
from contextlib import closing, nullcontext
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from tropha_cli.cli.common import check_output_path, echo_json
from tropha_cli.errors import DataError, InputError
from tropha_cli.vision.budgets import FRAME_TIMEOUT_MS, IMAGE_FILE_TIMEOUT_MS

if TYPE_CHECKING:
    import numpy as np

    from tropha_cli.vision.boards import BoardDetection, BoardSpec
    from tropha_cli.vision.calibration import CalibrationResult

# Detection budget per frame: images on disk are few and known to show the board, so the slower
# stages may run; video and live frames keep the default bound of detect_board (budgets.py).
IMAGE_TIMEOUT_MS = IMAGE_FILE_TIMEOUT_MS
STREAM_TIMEOUT_MS = FRAME_TIMEOUT_MS
# How many images the "no board anywhere" check inspects for a board-size mistake.
SIZE_CHECK_IMAGES = 3
# A live camera stops after this many frames even when fewer views were kept.
MAX_CAMERA_FRAMES = 3000


@click.command("calibrate")
@click.argument("images", nargs=-1, type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--video",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Calibrate from the frames of a video file.",
)
@click.option(
    "--camera",
    "camera_index",
    type=int,
    help="Calibrate from live camera N (cv2.VideoCapture index).",
)
@click.option(
    "--frames",
    type=click.IntRange(3, 500),
    default=30,
    show_default=True,
    help="Views to keep from --video or --camera (sharp, distinct).",
)
@click.option(
    "--board",
    type=click.Choice(["chessboard", "charuco"]),
    default="chessboard",
    show_default=True,
    help="Calibration target; charuco also needs --marker-mm (and --dictionary).",
)
@click.option(
    "--cols",
    type=click.IntRange(2, 100),
    required=True,
    help="Chessboard: INNER corners per row (10x7 squares = 9x6). ChArUco: squares per row.",
)
@click.option(
    "--rows",
    type=click.IntRange(2, 100),
    required=True,
    help="Chessboard: INNER corners per column. ChArUco: squares per column.",
)
@click.option(
    "--square-mm",
    type=click.FloatRange(min=0, min_open=True),
    required=True,
    help="Side of one square in mm.",
)
@click.option(
    "--marker-mm",
    type=click.FloatRange(min=0, min_open=True),
    help="ChArUco: side of one marker in mm.",
)
@click.option(
    "--dictionary", default="DICT_4X4_50", show_default=True, help="ChArUco: ArUco dictionary name."
)
@click.option(
    "--legacy-charuco", is_flag=True, help="ChArUco board made with OpenCV < 4.6 (even row count)."
)
@click.option(
    "--model",
    type=click.Choice(["none", "4", "5", "rational"]),
    default="5",
    show_default=True,
    help="Distortion model: 4 = k1 k2 p1 p2, 5 = + k3, rational = 8 coefficients.",
)
@click.option("--no-reject", is_flag=True, help="Keep outlier views in the solve.")
@click.option(
    "-o", "--output", type=click.Path(dir_okay=False, path_type=Path), help="Camera file to write."
)
@click.option(
    "--format",
    "file_format",
    type=click.Choice(["opencv", "ros"]),
    default="opencv",
    show_default=True,
    help="Camera file format: OpenCV FileStorage YAML or ROS camera_info YAML (both are read back).",
)
@click.option("--name", "camera_name", default="", help="Camera name stored in the file.")
@click.option(
    "--report",
    type=click.Path(file_okay=False, path_type=Path),
    help="Write per_view_error.png, residuals.png and coverage.png here.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def calibrate(
    images: tuple[Path, ...],
    video: Path | None,
    camera_index: int | None,
    frames: int,
    board: str,
    cols: int,
    rows: int,
    square_mm: float,
    marker_mm: float | None,
    dictionary: str,
    legacy_charuco: bool,
    model: str,
    no_reject: bool,
    output: Path | None,
    file_format: str,
    camera_name: str,
    report: Path | None,
    as_json: bool,
) -> None:
    """Calibrate a camera from views of a chessboard or ChArUco board.

    \b
    Examples:
      tropha calibrate left*.jpg --cols 9 --rows 6 --square-mm 25 -o camera.yaml
      tropha calibrate --video board.mp4 --cols 9 --rows 6 --square-mm 25 -o camera.yaml --format ros
      tropha calibrate *.png --board charuco --cols 7 --rows 5 --square-mm 40 --marker-mm 30
    Each image is reported as used, no board, or rejected (outlier view).
    """
    from tropha_cli.vision.calibration import MIN_VIEWS
    from tropha_cli.vision.calibration import calibrate as solve

    if sum([bool(images), video is not None, camera_index is not None]) != 1:
        raise InputError(
            "give exactly one source: IMAGE files, --video FILE or --camera N",
            hint="e.g. tropha calibrate left*.jpg --cols 9 --rows 6 --square-mm 25",
        )
    spec = _board_spec(board, cols, rows, square_mm, marker_mm, dictionary, legacy_charuco)
    if output is not None:
        check_output_path(output, what="camera file")  # before minutes of detection
    statuses: dict[str, dict[str, Any]] = {}
    # Progress goes to stderr, and only to a terminal: scripts and --json see clean output.
    progress = not as_json and sys.stderr.isatty()
    views = (
        _views_from_images(images, spec, statuses, progress)
        if images
        else _views_from_stream(video, camera_index, spec, frames, statuses, progress, not as_json)
    )
    if not views:
        raise _no_board_error(images, video, camera_index, spec, statuses)
    if len(views) < MIN_VIEWS:
        raise _too_few_error(views, spec, statuses)
    result = solve(views, model=model, reject_outliers=not no_reject, camera_name=camera_name)
    _mark_views(statuses, result)

    _write_outputs(output, file_format, report, result, spec, views)
    if as_json:
        echo_json(_as_dict(result, spec, statuses, output, file_format, report))
    else:
        _print_table(result, spec, statuses, output, report)


def _write_outputs(output, file_format, report, result, spec, views) -> None:
    """The camera file (-o) and the report's pictures (--report), when asked for."""
    if output is not None:
        from tropha_cli.vision.camera_file import save_camera_file

        save_camera_file(output, result.camera, file_format, _file_extras(result, spec))
    if report is not None:
        _write_report(report, result, {v.name: v.detection for v in views})


def _mark_views(statuses: dict[str, dict[str, Any]], result: Any) -> None:
    """Each view's status after the solve: used (with its error) or rejected as an outlier."""
    for name in result.per_view_px:
        statuses[name].update(status="used", error_px=result.per_view_px[name])
    for rejected in result.rejected:
        statuses[rejected.name].update(status="rejected", error_px=rejected.error_px)


def _board_spec(
    board: str,
    cols: int,
    rows: int,
    square_mm: float,
    marker_mm: float | None,
    dictionary: str,
    legacy: bool,
) -> BoardSpec:
    from tropha_cli.vision.boards import CharucoSpec, ChessboardSpec

    if board == "chessboard":
        return ChessboardSpec(cols, rows, square_mm / 1000.0)
    if marker_mm is None:
        raise InputError(
            "--board charuco needs --marker-mm",
            hint="give the side of one ArUco marker in mm, e.g. --marker-mm 30",
        )
    name = dictionary.upper()
    if not name.startswith("DICT_"):
        name = "DICT_" + name
    try:
        return CharucoSpec(
            cols, rows, square_mm / 1000.0, marker_mm / 1000.0, name, legacy_pattern=legacy
        )
    except ValueError as err:
        raise InputError(
            f"ChArUco board: {err}",
            hint="--cols/--rows count squares; --marker-mm < --square-mm; --dictionary like DICT_4X4_50, DICT_5X5_100, DICT_APRILTAG_36h11",
        ) from err


def _read_gray(path: Path) -> np.ndarray:
    from tropha_cli.vision.image_file import read_image

    return read_image(path, gray=True, hint="check the file name or the shell pattern")


def _views_from_images(
    images: tuple[Path, ...], spec: BoardSpec, statuses: dict[str, dict[str, Any]], progress: bool
) -> list:
    from tropha_cli.vision.boards import detect_board
    from tropha_cli.vision.calibration import CalibrationView

    names = _unique_names(images)
    views = []
    items = list(zip(images, names, strict=True))
    # No progressbar(hidden=...): that argument needs click 8.2, setup.cfg allows 8.1.
    bar_context = (
        click.progressbar(items, label="Detecting boards", file=sys.stderr)
        if progress
        else nullcontext(items)
    )
    with bar_context as bar:
        for path, name in bar:
            gray = _read_gray(path)
            detection = detect_board(gray, spec, timeout_ms=IMAGE_TIMEOUT_MS)
            size = (gray.shape[1], gray.shape[0])
            statuses[name] = {
                "name": name,
                "path": str(path),
                "size": size,
                "points": 0,
                "status": "no board",
                "error_px": None,
            }
            if detection is not None:
                statuses[name].update(points=len(detection), status="found")
                views.append(CalibrationView(name, detection, size))
    return views


def _unique_names(paths: tuple[Path, ...]) -> list[str]:
    """File names, or full paths where two files share a name."""
    names = [p.name for p in paths]
    return [str(p) if names.count(p.name) > 1 else p.name for p in paths]


def _frames(video: Path | None, camera_index: int | None) -> Generator[np.ndarray, None, None]:
    """Grey frames of a video file or a live camera, released when the caller stops."""
    import cv2

    from tropha_cli.hw.camera import Cv2Camera

    source = video if video is not None else camera_index
    assert source is not None  # the command checked that one source was given
    with Cv2Camera(source) as camera:
        limit = None if video is not None else MAX_CAMERA_FRAMES
        for frame in camera.frames(limit):
            image = frame.image
            yield cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image


def _views_from_stream(
    video: Path | None,
    camera_index: int | None,
    spec: BoardSpec,
    wanted: int,
    statuses: dict[str, dict[str, Any]],
    progress: bool,
    summary: bool,
) -> list:
    from tropha_cli.vision.boards import detect_board
    from tropha_cli.vision.calibration import CalibrationView, ViewSelector, edge_width_px

    source = str(video) if video is not None else f"camera {camera_index}"
    views: list = []
    selector: ViewSelector | None = None
    seen = {"frames": 0, "no board": 0, "blurred": 0, "similar": 0}
    try:
        # closing(): the capture is released as soon as enough views are kept.
        with closing(_frames(video, camera_index)) as stream:
            for index, gray in enumerate(stream):
                seen["frames"] += 1
                size = (gray.shape[1], gray.shape[0])
                selector = selector or ViewSelector(size)
                detection = detect_board(gray, spec, timeout_ms=STREAM_TIMEOUT_MS)
                if detection is None:
                    seen["no board"] += 1
                    continue
                reason = selector.offer(detection, edge_width_px(gray, spec, detection))
                if reason is not None:
                    seen[reason] += 1
                    continue
                name = f"frame{index:05d}"
                statuses[name] = {
                    "name": name,
                    "path": source,
                    "size": size,
                    "points": len(detection),
                    "status": "kept",
                    "error_px": None,
                }
                views.append(CalibrationView(name, detection, size))
                if progress:
                    click.echo(
                        f"\rkept {len(views)}/{wanted} views from {seen['frames']} frames",
                        err=True,
                        nl=False,
                    )
                if len(views) >= wanted:
                    break
    except KeyboardInterrupt:
        click.echo("\ninterrupted: calibrating with the views kept so far", err=True)
    if summary and seen["frames"]:
        click.echo(
            f"\n{source}: {seen['frames']} frames, {len(views)} kept, {seen['no board']} without board, "
            f"{seen['blurred']} blurred, {seen['similar']} too similar to a kept view",
            err=True,
        )
    return views


def _no_board_error(
    images: tuple[Path, ...],
    video: Path | None,
    camera_index: int | None,
    spec: BoardSpec,
    statuses: dict[str, dict[str, Any]],
) -> DataError:
    from tropha_cli.vision.boards import ChessboardSpec, find_size_mistake

    listed = ", ".join(list(statuses)[:10]) + (" ..." if len(statuses) > 10 else "")
    where = listed if images else (str(video) if video is not None else f"camera {camera_index}")
    message = f"no {spec.describe()} found in any image ({where})"
    if isinstance(spec, ChessboardSpec):
        for path in images[:SIZE_CHECK_IMAGES]:
            mistake = find_size_mistake(_read_gray(path), spec, timeout_ms=IMAGE_TIMEOUT_MS)
            if mistake is not None:
                return DataError(
                    f"{message}, but a {mistake.cols}x{mistake.rows} board was found in {path.name}",
                    hint=f"use --cols {mistake.cols} --rows {mistake.rows}: --cols/--rows count INNER corners "
                    "(where four squares meet), not squares",
                )
        return DataError(
            message,
            hint="check --cols/--rows: they count INNER corners (a board of 10x7 squares has 9x6); "
            "the whole board must be visible with a white border",
        )
    return DataError(
        message, hint="check --cols/--rows (squares), --dictionary and --legacy-charuco"
    )


def _too_few_error(views: list, spec: BoardSpec, statuses: dict[str, dict[str, Any]]) -> DataError:
    from tropha_cli.vision.calibration import MIN_VIEWS

    missing = [name for name, row in statuses.items() if row["status"] == "no board"]
    shown = ", ".join(missing[:10]) + (" ..." if len(missing) > 10 else "")
    found = ", ".join(v.name for v in views)
    return DataError(
        f"only {len(views)} usable view(s) of the {spec.describe()} ({found}); calibration needs "
        f"at least {MIN_VIEWS}" + (f"; no board found in {shown}" if missing else ""),
        hint="add images that show the whole board, tilted and at different places in the image",
    )


def _file_extras(result: CalibrationResult, spec: BoardSpec) -> dict[str, Any]:
    import numpy as np

    return {
        "board": spec.describe(),
        "distortion_model_choice": result.model,
        "nframes": len(result.per_view_px),
        "views": list(result.per_view_px),
        "per_view_reprojection_errors": np.array(list(result.per_view_px.values())).reshape(-1, 1),
        "std_deviations": dict(result.std),
        "rejected_views": [r.name for r in result.rejected],
        "coverage": {**result.coverage.bars, "fill": result.coverage.fill},
    }


def _write_report(
    directory: Path, result: CalibrationResult, detections: dict[str, BoardDetection]
) -> None:
    from tropha_cli.vision.calibration import report_figures

    try:
        directory.mkdir(parents=True, exist_ok=True)
        for stem, figure in report_figures(result, detections).items():
            figure.savefig(directory / f"{stem}.png", dpi=110)  # type: ignore[attr-defined]
    except OSError as err:
        raise DataError(
            f"cannot write the report to {directory}: {err.strerror or err}",
            hint="choose a writable --report folder",
        ) from err


def _as_dict(
    result: CalibrationResult,
    spec: BoardSpec,
    statuses: dict[str, dict[str, Any]],
    output: Path | None,
    file_format: str,
    report: Path | None,
) -> dict[str, Any]:
    cam = result.camera
    return {
        "camera_file": str(output) if output else None,
        "format": file_format,
        "board": spec.describe(),
        "model": result.model,
        "image_size": list(cam.image_size),
        "rms_px": result.rms_px,
        "fx": cam.fx,
        "fy": cam.fy,
        "cx": cam.cx,
        "cy": cam.cy,
        "camera_matrix": cam.camera_matrix,
        "dist_coeffs": cam.dist_coeffs,
        "std": result.std,
        "views": list(statuses.values()),
        "rejected": [
            {"name": r.name, "error_px": r.error_px, "threshold_px": r.threshold_px}
            for r in result.rejected
        ],
        "coverage": {**result.coverage.bars, "fill": result.coverage.fill},
        "warnings": result.warnings,
        "report": str(report) if report else None,
    }


def _print_table(
    result: CalibrationResult,
    spec: BoardSpec,
    statuses: dict[str, dict[str, Any]],
    output: Path | None,
    report: Path | None,
) -> None:
    width = max([len(n) for n in statuses] + [5])
    click.echo(f"{'view':<{width}}  {'status':<9} {'points':>6} {'error px':>9}")
    for name, row in statuses.items():
        error = f"{row['error_px']:.3f}" if row["error_px"] is not None else "-"
        click.echo(f"{name:<{width}}  {row['status']:<9} {row['points']:>6} {error:>9}")
    for r in result.rejected:
        click.echo(
            f"rejected {r.name}: error {r.error_px:.3f} px > {r.threshold_px:.3f} px (3 x median view error)"
        )
    cam = result.camera
    s = result.std
    click.echo("")
    click.echo(
        f"{spec.describe()}, model {result.model}, {len(result.per_view_px)} views, image {cam.image_size[0]}x{cam.image_size[1]}"
    )
    click.echo(f"RMS reprojection error  {result.rms_px:.4f} px")
    for key in ("fx", "fy", "cx", "cy"):
        click.echo(f"{key:<4} {getattr(cam, key):10.3f} px  +- {s.get(key, float('nan')):.3f}")
    from tropha_cli.vision.calibration import INTRINSIC_NAMES

    for key, value in zip(INTRINSIC_NAMES[4:], cam.dist_coeffs, strict=False):
        spread = f"+- {s[key]:.5f}" if key in s else "(fixed)"
        click.echo(f"{key:<4} {value:10.5f}     {spread}")
    bars = "  ".join(f"{k} {v:4.0%}" for k, v in result.coverage.bars.items())
    click.echo(f"coverage  {bars}  fill {result.coverage.fill:.0%}")
    for warning in result.warnings:
        click.echo(f"Warning: {warning}", err=True)
    if output:
        click.echo(f"wrote {output}")
    if report:
        click.echo(f"wrote per_view_error.png, residuals.png, coverage.png to {report}")
