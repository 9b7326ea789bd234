"""Camera files: read and write intrinsics as OpenCV FileStorage YAML or ROS camera_info YAML.

Both formats are YAML; OpenCV's parser reads both (and OpenCV's XML and JSON), so no YAML
library is needed. The format of a file is recognised from its content, not its name:
``camera_matrix`` stored as ``!!opencv-matrix`` (with ``dt``) is OpenCV, ``camera_matrix``
with ``rows``/``cols``/``data`` and a ``distortion_model`` is ROS.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from tropha_cli.atomic import atomic_write
from tropha_cli.errors import DataError, InputError
from tropha_cli.file_kinds import HEAD_BYTES, other_kind
from tropha_cli.vision.camera import CameraModel

CameraFileFormat = Literal["opencv", "ros"]

# ROS camera_calibration_parsers names (sensor_msgs/CameraInfo distortion_model values) and the
# number of coefficients each carries, in OpenCV order.
ROS_MODEL_BY_COUNT = {5: "plumb_bob", 8: "rational_polynomial"}
ROS_COUNT_BY_MODEL = {"plumb_bob": 5, "rational_polynomial": 8}

_FORMAT_HINT = (
    "give an OpenCV calibration file (camera_matrix, distortion_coefficients, image_width, "
    "image_height, as written by 'tropha calibrate' or OpenCV's calibration sample) or a ROS "
    "camera_info YAML (image_width, image_height, camera_matrix {rows, cols, data}, "
    "distortion_model, distortion_coefficients)"
)


def load_camera_file(path: Path | str) -> CameraModel:
    """Read a camera file in OpenCV or ROS format; the format is detected from the content."""
    path = Path(path)
    try:
        raw = path.read_bytes()
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise DataError(
            f"camera file {path} does not exist",
            hint="run 'tropha calibrate ... -o FILE' to make one",
        ) from None
    except UnicodeDecodeError as err:  # not text: say what it is, if it is plain
        kind = other_kind(raw[:HEAD_BYTES])
        if kind is not None:
            raise DataError(f"{path} is {kind}, not a camera file", hint=_FORMAT_HINT) from err
        raise DataError(
            f"camera file {path} cannot be read as text: {err}", hint=_FORMAT_HINT
        ) from err
    except OSError as err:
        raise DataError(
            f"camera file {path} cannot be read as text: {err}", hint=_FORMAT_HINT
        ) from err
    return parse_camera_text(text, source=str(path))


def parse_camera_text(text: str, source: str = "<text>") -> CameraModel:
    """Parse the content of a camera file (OpenCV or ROS YAML); ``source`` names it in errors."""
    fields = _parse_storage(text, source)
    if not isinstance(fields, dict):
        raise DataError(f"camera file {source} is not a YAML mapping", hint=_FORMAT_HINT)
    if "camera_matrix" not in fields:
        found = ", ".join(sorted(fields)) or "nothing"
        raise DataError(
            f"camera file {source} has no camera_matrix (found: {found}): unknown format",
            hint=_FORMAT_HINT,
        )
    matrix = fields["camera_matrix"]
    if isinstance(matrix, np.ndarray):
        return _from_opencv(fields, source)
    if isinstance(matrix, dict) and "data" in matrix:
        return _from_ros(fields, source)
    raise DataError(
        f"camera file {source}: camera_matrix is neither an !!opencv-matrix nor a {{rows, cols, data}} map",
        hint=_FORMAT_HINT,
    )


def save_camera_file(
    path: Path | str,
    model: CameraModel,
    format: CameraFileFormat = "opencv",
    extras: Mapping[str, Any] | None = None,
) -> None:
    """Write ``model`` atomically as OpenCV or ROS YAML; ``extras`` are added as top-level fields.

    extras values: numbers, strings, lists of numbers or numpy arrays (OpenCV format only: ROS
    tools ignore fields they do not know, so they are written there too, as plain YAML).
    """
    text = format_camera_text(model, format, extras)
    with atomic_write(Path(path), "w", what="camera file") as handle:
        handle.write(text)


def format_camera_text(
    model: CameraModel, format: CameraFileFormat = "opencv", extras: Mapping[str, Any] | None = None
) -> str:
    """The content of a camera file for ``model`` in the given format."""
    merged = dict(model.extras)
    merged.update(extras or {})
    if format == "opencv":
        return _to_opencv(model, merged)
    if format == "ros":
        return _to_ros(model, merged)
    raise InputError(
        f"unknown camera file format {format!r}", hint="use --format opencv or --format ros"
    )


def _parse_storage(text: str, source: str) -> Any:
    """The whole file as plain Python values (see :func:`_node_to_python`)."""
    if not text.strip():
        raise DataError(f"camera file {source} is empty", hint=_FORMAT_HINT)
    stripped = text.lstrip()
    # OpenCV's YAML reader needs a "%YAML" directive; ROS files have none. XML and JSON pass as is.
    added_lines = 0
    if not stripped.startswith(("%YAML", "<", "{")):
        text = "%YAML:1.0\n---\n" + text
        added_lines = 2
    try:
        storage = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except (cv2.error, SystemError) as err:
        # The Python binding raises SystemError with the cv2.error as its cause.
        cause = err.__cause__ if isinstance(err.__cause__, cv2.error) else err
        detail = _opencv_message(cause, added_lines)
        raise DataError(
            f"camera file {source} is not valid YAML: {detail}", hint=_FORMAT_HINT
        ) from err
    if not storage.isOpened():
        raise DataError(f"camera file {source} could not be parsed", hint=_FORMAT_HINT)
    # Nodes point into the storage: convert while it is alive.
    try:
        return _node_to_python(storage.root())
    finally:
        storage.release()


def _opencv_message(err: BaseException, added_lines: int) -> str:
    """The parser's own words from a cv2.error, e.g. ``line 3: Missing , between the elements``."""
    text = str(err)
    # The words may quote a character themselves ("Missing ':'"): take them up to the last quote.
    match = re.search(r"in function '\((\d+)\): (.*)'\s*$", text, re.DOTALL)
    if match:
        words = match.group(2)
        if words.startswith("Only collections as YAML streams"):  # plain text, a CSV ...
            words = "no 'key: value' fields (is it a camera file at all?)"
        return f"line {max(1, int(match.group(1)) - added_lines)}: {words}"
    match = re.search(r"error: \([^)]*\) (.*)", text)
    return match.group(1).strip() if match else type(err).__name__


def _node_to_python(node: cv2.FileNode) -> Any:
    """A FileNode as plain Python: dict, list, float/int, str, or an ndarray for opencv-matrix."""
    if node.isMap():
        keys = node.keys()
        if {"rows", "cols", "dt", "data"} <= set(keys):
            return node.mat()
        return {key: _node_to_python(node.getNode(key)) for key in keys}
    if node.isSeq():
        return [_node_to_python(node.at(i)) for i in range(node.size())]
    if node.isInt():
        return int(node.real())
    if node.isReal():
        return float(node.real())
    if node.isString():
        return node.string()
    return None


def _from_opencv(fields: dict[str, Any], source: str) -> CameraModel:
    matrix = _as_matrix(fields["camera_matrix"], (3, 3), "camera_matrix", source)
    if "distortion_coefficients" not in fields:
        raise DataError(
            f"camera file {source} has no distortion_coefficients",
            hint="add distortion_coefficients (an !!opencv-matrix of 4, 5, 8, 12 or 14 values; zeros for none)",
        )
    dist = _as_vector(fields["distortion_coefficients"], "distortion_coefficients", source)
    size = _image_size(fields, source)
    rms = fields.get("rms", fields.get("avg_reprojection_error"))
    known = {
        "camera_matrix",
        "distortion_coefficients",
        "image_width",
        "image_height",
        "rms",
        "camera_name",
    }
    extras = {k: v for k, v in fields.items() if k not in known}
    extras["format"] = "opencv"
    return _model(matrix, dist, size, str(fields.get("camera_name", "")), rms, extras, source)


def _from_ros(fields: dict[str, Any], source: str) -> CameraModel:
    matrix = _ros_matrix(fields["camera_matrix"], (3, 3), "camera_matrix", source)
    model_name = fields.get("distortion_model")
    if model_name is None:
        raise DataError(
            f"camera file {source} has no distortion_model",
            hint="add 'distortion_model: plumb_bob' (5 coefficients) or 'rational_polynomial' (8)",
        )
    if model_name not in ROS_COUNT_BY_MODEL:
        raise DataError(
            f"camera file {source}: distortion_model {model_name!r} is not supported",
            hint="tropha reads plumb_bob and rational_polynomial (OpenCV's model); recalibrate with 'tropha calibrate'",
        )
    if "distortion_coefficients" not in fields:
        raise DataError(
            f"camera file {source} has no distortion_coefficients",
            hint="add distortion_coefficients {rows: 1, cols: N, data: [...]}",
        )
    dist_field = fields["distortion_coefficients"]
    if isinstance(dist_field, dict):
        dist = _ros_matrix(dist_field, None, "distortion_coefficients", source).reshape(-1)
    else:
        dist = _as_vector(dist_field, "distortion_coefficients", source)
    expected = ROS_COUNT_BY_MODEL[model_name]
    if dist.size != expected:
        raise DataError(
            f"camera file {source}: distortion_model {model_name} needs {expected} coefficients, "
            f"distortion_coefficients has {dist.size}",
            hint="make distortion_model and the number of distortion_coefficients agree",
        )
    size = _image_size(fields, source)
    extras = {
        k: v
        for k, v in fields.items()
        if k
        not in {
            "camera_matrix",
            "distortion_coefficients",
            "image_width",
            "image_height",
            "camera_name",
            "rms",
        }
    }
    extras["format"] = "ros"
    return _model(
        matrix, dist, size, str(fields.get("camera_name", "")), fields.get("rms"), extras, source
    )


def _model(
    matrix: np.ndarray,
    dist: np.ndarray,
    size: tuple[int, int],
    name: str,
    rms: Any,
    extras: dict[str, Any],
    source: str,
) -> CameraModel:
    if not (matrix[0, 0] > 0 and matrix[1, 1] > 0) or not np.allclose(matrix[2], [0, 0, 1]):
        raise DataError(
            f"camera file {source}: camera_matrix {matrix.tolist()} is not a camera matrix "
            "(fx, fy > 0 and last row 0 0 1)",
            hint="check that camera_matrix is stored row by row: [fx, 0, cx, 0, fy, cy, 0, 0, 1]",
        )
    try:
        return CameraModel(
            matrix,
            dist,
            size,
            name=name,
            rms_px=float(rms) if isinstance(rms, int | float) else None,
            extras=extras,
        )
    except ValueError as err:
        raise DataError(f"camera file {source}: {err}", hint=_FORMAT_HINT) from err


def _image_size(fields: dict[str, Any], source: str) -> tuple[int, int]:
    values = []
    for key in ("image_width", "image_height"):
        value = fields.get(key)
        if value is None:
            raise DataError(
                f"camera file {source} has no {key}",
                hint=f"add '{key}: N' (pixels) for the image size the camera was calibrated at",
            )
        if not isinstance(value, int | float) or value <= 0 or float(value) != int(value):
            raise DataError(
                f"camera file {source}: {key} {value!r} is not a positive whole number",
                hint=f"write '{key}: N' in pixels",
            )
        values.append(int(value))
    return values[0], values[1]


def _as_matrix(value: Any, shape: tuple[int, int], key: str, source: str) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64) if isinstance(value, np.ndarray) else None
    if array is None or array.shape != shape or not np.all(np.isfinite(array)):
        got = getattr(array, "shape", type(value).__name__)
        raise DataError(
            f"camera file {source}: {key} must be a finite {shape[0]}x{shape[1]} matrix, got {got}",
            hint=f"store {key} as an !!opencv-matrix with rows: {shape[0]}, cols: {shape[1]}",
        )
    return array


def _as_vector(value: Any, key: str, source: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        array = None
    if array is None or array.size not in (0, 4, 5, 8, 12, 14) or not np.all(np.isfinite(array)):
        raise DataError(
            f"camera file {source}: {key} must hold 4, 5, 8, 12 or 14 numbers, got {value!r}",
            hint="OpenCV order: k1, k2, p1, p2[, k3[, k4, k5, k6]]",
        )
    return array


def _ros_matrix(value: Any, shape: tuple[int, int] | None, key: str, source: str) -> np.ndarray:
    if not isinstance(value, dict) or not {"rows", "cols", "data"} <= set(value):
        raise DataError(
            f"camera file {source}: {key} needs rows, cols and data",
            hint=f"write {key}: {{rows: R, cols: C, data: [R*C numbers, row by row]}}",
        )
    rows, cols, data = value["rows"], value["cols"], value["data"]
    ok = isinstance(rows, int) and isinstance(cols, int) and isinstance(data, list)
    ok = ok and len(data) == rows * cols and all(isinstance(v, int | float) for v in data)
    if not ok or (shape is not None and (rows, cols) != shape):
        want = f"{shape[0]}x{shape[1]}" if shape else "rows x cols"
        raise DataError(
            f"camera file {source}: {key} is not a {want} matrix (rows {rows!r}, cols {cols!r}, "
            f"{len(data) if isinstance(data, list) else type(data).__name__} data values)",
            hint="data must list rows*cols numbers, row by row",
        )
    return np.asarray(data, dtype=np.float64).reshape(rows, cols)


def _to_opencv(model: CameraModel, extras: dict[str, Any]) -> str:
    storage = cv2.FileStorage(
        "camera.yaml",
        cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | cv2.FILE_STORAGE_FORMAT_YAML,
    )
    storage.write("image_width", int(model.image_size[0]))
    storage.write("image_height", int(model.image_size[1]))
    if model.name:
        storage.write("camera_name", model.name)
    storage.write("camera_matrix", model.camera_matrix)
    # A column vector, as OpenCV's calibration sample writes it.
    # No coefficients is written as five zeros: OpenCV's reader returns an empty matrix as None.
    dist = model.dist_coeffs if model.dist_coeffs.size else np.zeros(5)
    storage.write("distortion_coefficients", dist.reshape(-1, 1))
    if model.rms_px is not None:
        storage.write("rms", float(model.rms_px))
    for key, value in extras.items():
        if key == "format":
            continue
        _write_opencv_value(storage, key, value)
    return storage.releaseAndGetString()


def _write_opencv_value(storage: cv2.FileStorage, key: str, value: Any) -> None:
    if isinstance(value, np.ndarray):
        storage.write(key, np.asarray(value, dtype=np.float64))
    elif isinstance(value, bool):
        storage.write(key, int(value))
    elif isinstance(value, int | float | str):
        storage.write(key, value)
    elif isinstance(value, list | tuple):
        storage.startWriteStruct(key, cv2.FILE_NODE_SEQ)
        for item in value:
            _write_opencv_value(storage, "", item)
        storage.endWriteStruct()
    elif isinstance(value, Mapping):
        storage.startWriteStruct(key, cv2.FILE_NODE_MAP)
        for sub_key, item in value.items():
            _write_opencv_value(storage, str(sub_key), item)
        storage.endWriteStruct()
    elif value is not None:
        raise TypeError(f"cannot store {key} of type {type(value).__name__} in a camera file")


def _to_ros(model: CameraModel, extras: dict[str, Any]) -> str:
    dist = model.dist_coeffs
    if dist.size == 4:
        dist = np.append(dist, 0.0)  # plumb_bob always carries k3
    elif dist.size == 0:
        dist = np.zeros(5)
    if dist.size not in ROS_MODEL_BY_COUNT:
        raise InputError(
            f"a ROS camera_info has no distortion model with {dist.size} coefficients",
            hint="use --format opencv, or calibrate with --model 5 or --model rational",
        )
    # camera_calibration's monocular calibrator: P from the optimal new camera matrix, alpha 0.
    new_matrix, _roi = cv2.getOptimalNewCameraMatrix(
        model.camera_matrix, dist, model.image_size, 0.0
    )
    projection = np.hstack([new_matrix, np.zeros((3, 1))])
    lines = [
        f"image_width: {model.image_size[0]}",
        f"image_height: {model.image_size[1]}",
        f"camera_name: {model.name or 'camera'}",
        _ros_block("camera_matrix", model.camera_matrix),
        f"distortion_model: {ROS_MODEL_BY_COUNT[dist.size]}",
        _ros_block("distortion_coefficients", dist.reshape(1, -1)),
        _ros_block("rectification_matrix", np.eye(3)),
        _ros_block("projection_matrix", projection),
    ]
    if model.rms_px is not None:
        lines.append(f"rms: {_yaml_number(model.rms_px)}")
    for key, value in extras.items():
        if key in {"format", "rectification_matrix", "projection_matrix", "distortion_model"}:
            continue
        lines.append(_yaml_field(key, value))
    return "\n".join(lines) + "\n"


def _ros_block(key: str, matrix: np.ndarray) -> str:
    rows, cols = matrix.shape
    data = ", ".join(_yaml_number(v) for v in matrix.reshape(-1))
    return f"{key}:\n  rows: {rows}\n  cols: {cols}\n  data: [{data}]"


def _yaml_field(key: str, value: Any) -> str:
    if isinstance(value, np.ndarray) and value.ndim == 2:
        return _ros_block(key, np.asarray(value, dtype=np.float64))
    if isinstance(value, list | tuple) and not all(isinstance(v, int | float) for v in value):
        return f"{key}: {json.dumps(list(value))}"  # a JSON list is a valid YAML flow sequence
    if isinstance(value, np.ndarray | list | tuple):
        flat = np.asarray(value, dtype=np.float64).reshape(-1)
        return f"{key}: [{', '.join(_yaml_number(v) for v in flat)}]"
    if isinstance(value, bool):
        return f"{key}: {int(value)}"
    if isinstance(value, int | float):
        return f"{key}: {_yaml_number(value)}"
    if isinstance(value, str):
        return f"{key}: {json.dumps(value)}"  # a JSON string is a valid YAML scalar
    if isinstance(value, Mapping):
        inner = "\n".join(
            "  " + _yaml_field(str(k), v).replace("\n", "\n  ") for k, v in value.items()
        )
        return f"{key}:\n{inner}"
    raise TypeError(f"cannot store {key} of type {type(value).__name__} in a camera file")


def _yaml_number(value: float) -> str:
    if isinstance(value, int | np.integer) and not isinstance(value, bool):
        return str(int(value))
    return repr(float(value))
