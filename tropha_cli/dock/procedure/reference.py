"""The dock reference (``dock_ref.toml``): the marker seen from the docking position, and context.

    format = "tropha-dock-ref"
    version = 1
    marker = "chessboard:7x6:20"        # the marker spec
    reprojection_px = 0.08               # of the training pose

    [ca_T_m]                             # the marker in the docking camera frame (OpenCV optical)
    rotation = [[...], [...], [...]]
    translation_mm = [x, y, z]

    [mount]                              # as in the mount file (mm, degrees)
    x_mm = ... (y_mm, z_mm, roll_deg, pitch_deg, yaw_deg)

    [camera]                             # the camera that trained it
    image_size = [640, 480]
    camera_matrix = [[...], [...], [...]]
    dist_coeffs = [...]

The camera is stored so that using the reference with another camera is detected: the same
pixels mean a different pose with other intrinsics.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tropha_cli.config import Document, Table
from tropha_cli.config import document as config_document
from tropha_cli.errors import DataError, InputError
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.mount_file import mount_to_table, parse_mount
from tropha_cli.geometry.transforms import is_rotation, make_transform
from tropha_cli.vision.camera import CameraModel

FORMAT = "tropha-dock-ref"
VERSION = 1
# Two cameras count as the same when focal lengths and principal point agree within this
# fraction of the focal length (0.5 % ~ 3 px at f = 600 px: recalibrating one camera stays
# within it, another lens or resolution does not) and the distortion within DIST_TOL.
INTRINSICS_TOL_FRAC = 0.005
DIST_TOL = 0.02
HINT = "train one with 'tropha dock train IMAGE --camera-file ... --marker ... --mount ... -o FILE'"


@dataclass(frozen=True)
class DockReference:
    """What training at the docking position stored: CA_T_M, the marker, mount and camera."""

    ca_T_m: np.ndarray
    marker: str
    mount: CameraMount
    camera: CameraModel
    reprojection_px: float = math.nan


def reference_to_toml(ref: DockReference) -> str:
    """The TOML text of a dock reference (read back by :func:`parse_reference`)."""
    lines = [
        f'format = "{FORMAT}"',
        f"version = {VERSION}",
        f"marker = {_toml_str(ref.marker)}",
        f"reprojection_px = {_num(ref.reprojection_px)}",
        "",
        "[ca_T_m]",
        f"rotation = {_matrix(ref.ca_T_m[:3, :3])}",
        f"translation_mm = {_vector(ref.ca_T_m[:3, 3] * 1000)}",
        "",
        "[mount]",
        *(f"{key} = {_num(value)}" for key, value in mount_to_table(ref.mount).items()),
        "",
        "[camera]",
        f"name = {_toml_str(ref.camera.name)}",
        f"image_size = [{ref.camera.image_size[0]}, {ref.camera.image_size[1]}]",
        f"camera_matrix = {_matrix(ref.camera.camera_matrix)}",
        f"dist_coeffs = {_vector(ref.camera.dist_coeffs)}",
        "",
    ]
    return "\n".join(lines)


def parse_reference(document: Mapping[str, Any] | Document, source: str = "") -> DockReference:
    """The dock reference in a parsed ``dock_ref.toml``; ``source`` names the file in errors.

    The marker spec is checked here: a bad spec in the file is the file's fault (DataError
    naming it and the field), not a bad ``--marker`` option.
    """
    doc = document if isinstance(document, Document) else config_document(document, source)
    doc.what, doc.hint = "dock reference", HINT
    top = doc.root()
    if top.raw("format", None) != FORMAT:
        raise top.error(
            "format", f'{doc.source} is not a tropha dock reference (no format = "{FORMAT}")'
        )
    version = top.raw("version", None)
    if version != VERSION:
        raise top.error(
            "version",
            f"{doc.source} is dock reference version {version!r}; this tropha reads {VERSION}",
        )
    from tropha_cli.vision.marker import parse_marker_spec  # OpenCV: only when a file is read

    marker = top.get("marker", str)
    try:
        parse_marker_spec(marker, option="field 'marker'")
    except InputError as err:
        raise top.error("marker", err.message, hint=err.hint) from None
    pose = top.table("ca_T_m")
    rotation = _array(pose, "rotation", (3, 3))
    if not is_rotation(rotation, tol=1e-4):
        raise pose.error("rotation", "[ca_T_m] rotation is not a rotation matrix")
    translation_mm = _array(pose, "translation_mm", (3,))
    pose.done()
    mount = parse_mount(top)
    cam = top.table("camera")
    size = _array(cam, "image_size", (2,))
    try:
        camera = CameraModel(
            _array(cam, "camera_matrix", (3, 3)),
            np.asarray(cam.raw("dist_coeffs", []), dtype=np.float64),
            (int(size[0]), int(size[1])),
            name=cam.get("name", str, ""),
        )
    except (TypeError, ValueError) as err:
        raise cam.error(None, f"[camera] is malformed: {err}") from err
    cam.done()
    reprojection = top.get("reprojection_px", float, math.nan)  # nan: not measured
    top.done()
    return DockReference(
        make_transform(rotation, translation_mm / 1000), marker, mount, camera, reprojection
    )


def camera_mismatch(trained: CameraModel, current: CameraModel) -> str | None:
    """Why ``current`` is not the camera that trained a reference, or None if it is the same."""
    if tuple(trained.image_size) != tuple(current.image_size):
        return f"image size {current.image_size[0]}x{current.image_size[1]} instead of {trained.image_size[0]}x{trained.image_size[1]}"
    scale = max(trained.fx, trained.fy)
    for label, a, b in (
        ("fx", trained.fx, current.fx),
        ("fy", trained.fy, current.fy),
        ("cx", trained.cx, current.cx),
        ("cy", trained.cy, current.cy),
    ):
        if abs(a - b) > INTRINSICS_TOL_FRAC * scale:
            return f"{label} {b:.1f} px instead of {a:.1f} px"
    n = max(trained.dist_coeffs.size, current.dist_coeffs.size)
    da = np.zeros(n)
    db = np.zeros(n)
    da[: trained.dist_coeffs.size] = trained.dist_coeffs
    db[: current.dist_coeffs.size] = current.dist_coeffs
    if np.max(np.abs(da - db), initial=0.0) > DIST_TOL:
        return "different lens distortion coefficients"
    return None


def check_camera(ref: DockReference, current: CameraModel, source: str, what: str) -> None:
    """Raise DataError if ``current`` (described by ``what``) is not the camera of the reference."""
    reason = camera_mismatch(ref.camera, current)
    if reason is not None:
        raise DataError(
            f"dock reference {source} was made with another camera: {what} has {reason}",
            hint="train the dock reference again with this camera ('tropha dock train ...')",
        )


def check_image_size(
    ref: DockReference, image_size: tuple[int, int], source: str, image: str
) -> None:
    """Raise DataError if an image is not of the size of the reference's camera."""
    if tuple(image_size) != tuple(ref.camera.image_size):
        w, h = ref.camera.image_size
        raise DataError(
            f"dock reference {source} was made with another camera: image {image} is "
            f"{image_size[0]}x{image_size[1]}, the reference camera {w}x{h}",
            hint="use images of the camera that trained the reference, or train it again",
        )


def _array(table: Table, key: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        value = np.asarray(table.raw(key), dtype=np.float64)
    except (TypeError, ValueError):
        value = np.zeros(0)
    if value.shape != shape or not np.all(np.isfinite(value)):
        raise table.error(
            key, f"field '{table.field(key)}' is not a {'x'.join(map(str, shape))} array of numbers"
        )
    return value


def _num(value: float) -> str:
    value = float(value)
    if math.isnan(value):
        return "nan"
    return repr(value)


def _vector(values: Sequence[float] | np.ndarray) -> str:
    return "[" + ", ".join(_num(v) for v in np.asarray(values, dtype=np.float64).reshape(-1)) + "]"


def _matrix(matrix: np.ndarray) -> str:
    return "[" + ", ".join(_vector(row) for row in np.asarray(matrix, dtype=np.float64)) + "]"


def _toml_str(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'
