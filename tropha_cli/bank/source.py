"""Finding bank and query images on disk: path patterns with {robot} and {angle}, robots.toml."""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

from tropha_cli.bank.model import RobotInfo
from tropha_cli.errors import DataError, InputError

log = logging.getLogger(__name__)

ROBOTS_FILE = "robots.toml"
_FIELD = re.compile(r"\{(robot|angle)\}")


@dataclass(frozen=True)
class SourceImage:
    """One image file with the robot name and viewpoint angle read from its path."""

    path: Path
    robot: str
    angle_deg: float


def pattern_regex(pattern: str) -> re.Pattern[str]:
    """The regular expression for a path pattern with the fields ``{robot}`` and ``{angle}``."""
    fields = _FIELD.findall(pattern)
    if sorted(fields) != ["angle", "robot"]:
        raise InputError(
            f"--pattern {pattern!r} must contain {{robot}} and {{angle}} exactly once each",
            hint="for example --pattern '{robot}/{angle}.png' or --pattern 'obj{robot}__{angle}.png'",
        )
    parts = []
    pos = 0
    for m in _FIELD.finditer(pattern):
        parts.append(re.escape(pattern[pos : m.start()]))
        parts.append(
            r"(?P<robot>[^/]+?)" if m.group(1) == "robot" else r"(?P<angle>-?\d+(?:\.\d+)?)"
        )
        pos = m.end()
    parts.append(re.escape(pattern[pos:]))
    return re.compile("".join(parts) + r"\Z")


def find_images(
    src: Path, pattern: str, angles_deg: list[float] | None = None
) -> list[SourceImage]:
    """Images under ``src`` whose relative path matches ``pattern``, at the given angles if any.

    Raises DataError when the folder does not exist, nothing matches, or two files give the same
    robot and angle.
    """
    src = Path(src)
    if not src.is_dir():
        raise DataError(
            f"image source {src} is not a folder", hint="give the folder that holds the images"
        )
    regex = pattern_regex(pattern)
    found: dict[tuple[str, float], SourceImage] = {}
    for path in sorted(p for p in src.rglob("*") if p.is_file()):
        m = regex.match(path.relative_to(src).as_posix())
        if not m:
            continue
        angle = float(m.group("angle")) % 360.0
        key = (m.group("robot"), angle)
        if key in found:
            raise DataError(
                f"two images for robot {key[0]!r} at {angle:g} degrees: {found[key].path} and {path}",
                hint="keep one image per robot and angle, or narrow --pattern",
            )
        found[key] = SourceImage(path, key[0], angle)
    images = list(found.values())
    if not images:
        raise DataError(
            f"no image under {src} matches --pattern {pattern!r}",
            hint="the pattern is matched against paths relative to the folder, e.g. 'R1/45.png' for '{robot}/{angle}.png'",
        )
    log.info("%d images under %s match %r", len(images), src, pattern)
    if angles_deg is not None:
        wanted = {round(a, 6) for a in angles_deg}
        images = [im for im in images if round(im.angle_deg, 6) in wanted]
        log.info("%d of them at the requested angles", len(images))
        if not images:
            raise DataError(
                f"images under {src} match the pattern but none is at the requested angles "
                f"({', '.join(f'{a:g}' for a in angles_deg)})",
                hint="check --angles against the angles in the file names",
            )
    return sorted(images, key=lambda im: (_natural_key(im.robot), im.angle_deg))


def _natural_key(name: str) -> list:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def load_robots_file(src: Path, robot_names: list[str]) -> list[RobotInfo]:
    """Robot descriptions from ``src/robots.toml`` (optional) for the given robots, in that order.

    The file has one table per robot: ``[robot.NAME]`` with optional ``label`` and
    ``coil_view_deg`` (the viewpoint from which the coil side is seen); other keys of a robot's
    table are kept for the docking step. Anything else at the top level is an error.
    """
    from tropha_cli.config import Table, read_document

    path = Path(src) / ROBOTS_FILE
    tables = None
    if path.is_file():
        doc = read_document(path, "robots file", hint="see bank/robots.example.toml for the format")
        top = doc.root()
        if "robot" in top and not isinstance(top.data["robot"], dict):
            raise top.error("robot", "'robot' must be a table of [robot.NAME] tables")
        tables = top.table("robot", default={})
        top.done()
        unknown = sorted(set(tables.keys()) - set(robot_names))
        if unknown:
            log.warning("%s describes robots with no image: %s", path, ", ".join(unknown))
    robots = []
    for name in robot_names:
        if tables is None or name not in tables:
            robots.append(RobotInfo(name))
            continue
        if not isinstance(tables.data[name], dict):
            raise tables.error(
                name,
                f"robot.{name} must be a table, got {tables.data[name]!r}",
                hint=f"write it as [robot.{name}] followed by its keys",
            )
        table: Table = tables.table(name)
        coil = table.raw("coil_view_deg", None)
        if coil is not None and (isinstance(coil, bool) or not isinstance(coil, (int, float))):
            raise table.error(
                "coil_view_deg",
                f"robot.{name}.coil_view_deg must be a number of degrees, got {coil!r}",
                hint="the viewpoint angle from which the coil side is seen, e.g. coil_view_deg = 90",
            )
        if coil is not None:
            coil = table.number("coil_view_deg") % 360.0
        label = table.get("label", str, "")
        robots.append(RobotInfo(name, label, coil, table.rest()))
    return robots


def read_image(path: Path):
    """The image at ``path`` as a numpy array (any depth), or None when it is unreadable."""
    from tropha_cli.vision.image_file import try_read_image

    return try_read_image(path)
