"""``tropha marker``: find the docking marker in an image and measure its pose."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from tropha_cli.cli.common import echo_json
from tropha_cli.vision.budgets import IMAGE_FILE_TIMEOUT_MS, MAX_TIMEOUT_MS

if TYPE_CHECKING:
    from tropha_cli.vision.marker import MarkerPose, MarkerSpec

MARKER_HELP = (
    "Marker spec: chessboard:COLSxROWS:SQUARE_MM (inner corners), "
    "charuco:SXxSY:SQUARE_MM:MARKER_MM[:DICT] or apriltag:FAMILY:ID:SIZE_MM."
)
CAMERA_FILE_HELP = "Camera intrinsics (OpenCV or ROS YAML, from 'tropha calibrate')."


def camera_file_option(
    required: bool = True, help_text: str = CAMERA_FILE_HELP
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """The ``--camera-file`` option of the commands that need a camera (either YAML format)."""
    return click.option(
        "--camera-file",
        type=click.Path(dir_okay=False, path_type=Path),
        required=required,
        help=help_text,
    )


def timeout_option() -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """The ``--timeout-ms`` option of the commands that search an image file for the marker."""
    return click.option(
        "--timeout-ms",
        type=click.FloatRange(1, MAX_TIMEOUT_MS),
        default=IMAGE_FILE_TIMEOUT_MS,
        show_default=True,
        help="Bound on the marker search in the image file; a search cut short says so "
        "(timed_out), it does not claim there is no marker.",
    )


def no_marker_text(image: Path, what: str, pose: MarkerPose, timeout_ms: float) -> str:
    """The line that says the marker was not found, or that the search ran out of time."""
    if pose.timed_out:
        return f"{image}: no {what} found within the {timeout_ms:g} ms budget (search cut short)"
    return f"{image}: no {what} found"


def echo_not_found(image: Path, what: str, pose: MarkerPose, timeout_ms: float) -> None:
    """Say the marker was not found (stdout) and, if time ran out, what to do (stderr)."""
    from tropha_cli.vision.marker import timed_out_hint

    click.echo(no_marker_text(image, what, pose, timeout_ms))
    if pose.timed_out:
        click.echo(f"Hint: {timed_out_hint(timeout_ms)}", err=True)


def not_found_json(result: dict[str, Any], timeout_ms: float) -> dict[str, Any]:
    """A found: false result, with the hint to raise the budget when the search timed out."""
    from tropha_cli.vision.marker import timed_out_hint

    if result.get("timed_out"):
        return {**result, "timeout_ms": timeout_ms, "hint": timed_out_hint(timeout_ms)}
    return result


def part_of_board_warning(gray: Any, spec: MarkerSpec) -> str | None:
    """For a chessboard found in an image file: a warning when a grid one row or column larger
    is in the image too (the pose may be of a part of the board, off by whole squares)."""
    from tropha_cli.vision.boards import ChessboardSpec, larger_grid_seen
    from tropha_cli.vision.marker import format_marker_spec

    if not isinstance(spec, ChessboardSpec):
        return None
    larger = larger_grid_seen(gray, spec)
    if larger is None:
        return None
    return (
        f"a {larger.cols}x{larger.rows} grid is in the image too: if the board is larger "
        f"than {spec.cols}x{spec.rows} inner corners, this pose is of a part of it and off by "
        f"whole squares (count the inner corners; --marker {format_marker_spec(larger)})"
    )


def board_size_hint(gray: Any, spec: MarkerSpec, timeout_ms: float) -> str | None:
    """For a chessboard not found in an image file: a hint naming the size of the board that is
    there (the size search of ``tropha calibrate``)."""
    from tropha_cli.vision.boards import ChessboardSpec, find_size_mistake
    from tropha_cli.vision.marker import format_marker_spec

    if not isinstance(spec, ChessboardSpec):
        return None
    mistake = find_size_mistake(gray, spec, timeout_ms=timeout_ms)
    if mistake is None:
        return None
    return (
        f"a {mistake.cols}x{mistake.rows} board is in the image: "
        f"--marker {format_marker_spec(mistake)} (inner corners)"
    )


@click.group("marker")
def marker() -> None:
    """Docking marker: detection and pose in the camera frame."""


@marker.command("pose")
@click.argument("image", type=click.Path(dir_okay=False, path_type=Path))
@camera_file_option()
@click.option("--marker", "marker_text", required=True, help=MARKER_HELP)
@timeout_option()
@click.option("--json", "as_json", is_flag=True, help="Print JSON for scripts.")
def pose(
    image: Path, camera_file: Path, marker_text: str, timeout_ms: float, as_json: bool
) -> None:
    """Pose of the marker in IMAGE: rotation, translation (mm), reprojection error, ambiguity.

    \b
    Examples:
      tropha marker pose view.png --camera-file camera.yaml --marker chessboard:7x6:20
      tropha marker pose view.png --camera-file camera.yaml --marker apriltag:36h11:3:80 --json

    The pose is the marker frame in the OpenCV camera frame (x right, y down, z forward); the
    marker's z axis is the board's normal (into the board). "Ambiguous" means the two planar
    pose solutions fit almost equally well. A missing marker is a result (found: false, exit
    code 0), not an error; a search that ran out of --timeout-ms says so (timed_out: true).
    """
    from tropha_cli.dock.run.files import read_gray_image
    from tropha_cli.vision.camera_file import load_camera_file
    from tropha_cli.vision.marker import estimate_marker_pose, parse_marker_spec

    spec = parse_marker_spec(marker_text)
    symmetric = warn_if_symmetric(spec)
    camera = load_camera_file(camera_file)
    gray = read_gray_image(image)
    _check_image_size(gray.shape, camera.image_size, image, camera_file)
    result = estimate_marker_pose(gray, spec, camera, timeout_ms=timeout_ms)
    warning = part_of_board_warning(gray, spec) if result.found else None
    size_hint = None
    if not result.found and not result.timed_out:
        size_hint = board_size_hint(gray, spec, timeout_ms)
    if as_json:
        out = not_found_json(result.to_json(), timeout_ms)
        warnings = [text for text in (symmetric, warning) if text]
        notes = {"warnings": warnings, "hint": size_hint}
        echo_json({**out, **{key: value for key, value in notes.items() if value}})
        return
    if warning:
        click.echo(f"Warning: {warning}", err=True)
    if not result.found:
        echo_not_found(image, spec.describe(), result, timeout_ms)
        if size_hint:
            click.echo(f"Hint: {size_hint}", err=True)
        return
    t_mm = result.translation_m * 1000
    click.echo(f"{image}: {spec.describe()}")
    click.echo(f"  translation   {t_mm[0]:9.2f} {t_mm[1]:9.2f} {t_mm[2]:9.2f} mm (camera frame)")
    click.echo(f"  distance      {float((t_mm**2).sum()) ** 0.5:9.2f} mm")
    for i, row in enumerate(result.rotation):
        label = "rotation" if i == 0 else ""
        click.echo(f"  {label:<13} {row[0]:9.5f} {row[1]:9.5f} {row[2]:9.5f}")
    click.echo(f"  reprojection  {result.reprojection_px:9.3f} px RMS")
    ratio = result.ambiguity_ratio
    ratio_text = "single solution" if math.isinf(ratio) else f"second solution {ratio:.1f}x worse"
    flag = "AMBIGUOUS" if result.ambiguous else "unambiguous"
    click.echo(f"  pose          {flag} ({ratio_text})")


SYMMETRIC_WARNING = (
    "this chessboard looks the same turned by 180 degrees, so its pose can flip; "
    "prefer odd x even inner corners (e.g. 7x6)"
)


def warn_if_symmetric(spec: MarkerSpec) -> str | None:
    """Warn on stderr about a chessboard whose corner order (and pose) can flip by 180 degrees;
    the warning, or None."""
    from tropha_cli.vision.marker import is_symmetric

    if not is_symmetric(spec):
        return None
    click.echo(f"Warning: {SYMMETRIC_WARNING}", err=True)
    return SYMMETRIC_WARNING


def _check_image_size(
    shape: tuple[int, ...], size: tuple[int, int], image: Path, camera_file: Path
) -> None:
    from tropha_cli.errors import DataError

    height, width = shape[:2]
    if (width, height) != tuple(size):
        raise DataError(
            f"image {image} is {width}x{height} but camera file {camera_file} is for {size[0]}x{size[1]}",
            hint="use the camera file calibrated for this camera at this resolution",
        )
