"""Small helpers shared by the command modules: JSON output, range parsing, progress bars,
output paths checked before the work, the options of commands that calibrate on a marker."""

from __future__ import annotations

import errno
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from tropha_cli.errors import DataError, InputError

# More values than this is a typo in the step (0:360:0.0001), not a plan: refuse it before the
# list fills the memory.
MAX_RANGE_VALUES = 100_000
SAME_VALUE_DECIMALS = (
    6  # list values equal to 1e-6 are one point (tropha_cli.rig.plan.KEY_DECIMALS)
)


def echo_json(obj: Any) -> None:
    """Print one JSON object on stdout (numpy scalars and arrays included)."""
    click.echo(json.dumps(obj, indent=2, default=_json_default))


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def parse_range(
    text: str, option: str, example: str = "-20:20:1", maximum: float | None = None
) -> list[float]:
    """Parse ``start:stop:step`` (both ends included, as in MATLAB) or a comma list of numbers.

    ``-20:20:1`` -> 41 values -20 .. 20; ``-30:30:5`` -> 13 values; ``5`` -> [5].
    Angle options wrap with :func:`parse_angles` so that ``0:360:45`` gives 0 .. 315.

    Decisions: a stop that is not on the grid of the step (``0:10:3``) is refused, with the
    nearest stops that are, rather than silently left out or added: "both ends included" would
    otherwise be false for the end the user wrote. A step that walks away from the stop
    (``5:-5:1``) is refused naming the sign. A list that names a value twice (``0,0,1``) is
    refused rather than deduplicated: a grid point is measured once, and a repeat is more likely
    a typo than a wish (values equal to 1e-6 are one point, as a sweep's resume keys them).
    ``maximum``: the largest value the option takes; no hint suggests a stop beyond it.
    """
    usage = (
        f"write start:stop:step (both ends included), e.g. {option} {example}, "
        "or a list like 0,5,10"
    )
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) != 3 or not all(math.isfinite(p) for p in parts):
                raise ValueError
            start, stop, step = parts
            return _grid(text, option, start, stop, step, maximum=maximum)
        values = [float(p) for p in text.split(",") if p.strip()]
        if not values or not all(math.isfinite(v) for v in values):
            raise ValueError
    except ValueError:
        raise InputError(f"{option} {text!r} is not a range", hint=usage) from None
    first: dict[float, float] = {}  # key -> the value that first gave it
    for v in values:
        key = round(v, SAME_VALUE_DECIMALS)
        if key in first:
            same = (
                f"{v:g} twice"
                if v == first[key]
                else f"{first[key]:g} and {v:g} (one point to 1e-6)"
            )
            raise InputError(
                f"{option} {text!r} lists {same}; each value is measured once",
                hint=f"drop the repeat: {option} {','.join(f'{u:g}' for u in _unique(values))}",
            )
        first[key] = v
    return values


def _grid(
    text: str, option: str, start: float, stop: float, step: float, maximum: float | None = None
) -> list[float]:
    """The values of ``start:stop:step``, refusing a zero or wrong-way step and an off-grid stop."""
    if step == 0:
        raise InputError(f"{option} {text!r} has step 0", hint="give a step, e.g. 0:10:1")
    if stop != start and (stop - start) / step < 0:
        direction = "down" if stop < start else "up"
        raise InputError(
            f"{option} {text!r}: the step {step:g} has the wrong sign to go {direction} from "
            f"{start:g} to {stop:g}",
            hint=f"use {option} {start:g}:{stop:g}:{-step:g}",
        )
    steps = (stop - start) / step
    whole = round(steps)
    if abs(steps - whole) > 1e-9 * max(1.0, abs(steps)):
        below = round(start + math.floor(steps) * step, 9)
        above = round(start + math.ceil(steps) * step, 9)
        stops = [below] + ([above] if maximum is None or above <= maximum else [])
        raise InputError(
            f"{option} {text!r}: the stop {stop:g} is not on the grid of step {step:g} from {start:g}",
            hint=f"both ends are included: use {option} "
            + " or ".join(f"{start:g}:{s:g}:{step:g}" for s in stops),
        )
    count = whole + 1
    if count > MAX_RANGE_VALUES:
        raise InputError(
            f"{option} {text!r} has {count} values (at most {MAX_RANGE_VALUES})",
            hint="use a larger step",
        )
    return [round(start + i * step, 9) for i in range(count)]


def _unique(values: list[float]) -> list[float]:
    """The values without repeats (equal to 1e-6), in their order."""
    out: dict[float, float] = {}
    for v in values:
        out.setdefault(round(v, SAME_VALUE_DECIMALS), v)
    return list(out.values())


def parse_angles(text: str, option: str) -> list[float]:
    """Parse an angle range in degrees, each in 0..360; 360 is the same view as 0 and is dropped."""
    parts = text.split(":")
    try:
        start, stop, step = (float(p) for p in parts) if len(parts) == 3 else (0.0, 0.0, 0.0)
    except ValueError:
        start = stop = step = 0.0
    if (
        step > 0
        and abs(stop - start - 360.0) < 1e-9
        and abs(360.0 / step - round(360.0 / step)) > 1e-9
    ):
        # A whole turn whose step does not divide it: the last view would be closer to the first
        # than the step. Offer the steps that divide 360 on either side, and the stop below.
        divisors = [d for d in range(1, 361) if 360 % d == 0]
        lower = max((d for d in divisors if d < step), default=1)
        upper = min((d for d in divisors if d > step), default=360)
        last = start + math.floor(360.0 / step) * step
        raise InputError(
            f"{option} {text!r}: a step of {step:g} deg does not divide the whole turn",
            hint=f"for views evenly spaced round the turn use {option} {start:g}:{stop:g}:{lower} "
            f"or {start:g}:{stop:g}:{upper}; or stop at {last:g}: {start:g}:{last:g}:{step:g}",
        )
    values = parse_range(text, option, example="0:360:45", maximum=360.0)
    bad = [v for v in values if not 0.0 <= v <= 360.0]
    if bad:
        raise InputError(
            f"{option} {text!r} has angle {bad[0]:g} outside 0..360 degrees",
            hint="viewpoint angles are degrees counter-clockwise from the robot's right side, 0..360",
        )
    wrapped: list[float] = []
    for v in values:
        v = v % 360.0
        if v not in wrapped:
            wrapped.append(v)
    return wrapped


def progress_bar(length: int, label: str, *, quiet: bool = False) -> Any:
    """A click progress bar with an ETA on stderr (stdout stays clean for --json); use as a
    context manager. Hidden when ``quiet`` (--json) or when stderr is not a terminal (piped,
    a log file): there it would only be noise."""
    hidden = quiet or not sys.stderr.isatty()
    return click.progressbar(
        length=length, label=label, file=sys.stderr, show_eta=True, hidden=hidden
    )


def check_output_path(path: Path, option: str = "-o", what: str = "file") -> None:
    """Refuse an output path that cannot be written, before the work that would fill it.

    The file is written later through ``atomic_write`` (a temporary file in the same folder,
    missing folders made), so this probes exactly that: a folder in the way, or a nearest
    existing folder in which no file can be made (read-only, /proc, no permission; root passes
    permission checks, so ``os.access`` would not do). Raises DataError naming ``option``.
    """
    path = Path(path)
    hint = f"give {option} a file path in a writable folder"
    if path.is_dir():
        raise DataError(f"cannot write {what} {path}: it is a folder", hint=hint)
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise DataError(f"cannot write {what} {path}: {folder} is not a folder", hint=hint)
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=folder)
    except OSError as err:
        reason = err.strerror or os.strerror(err.errno or errno.EACCES)
        raise DataError(
            f"cannot write {what} {path}: no file can be made in {folder} ({reason})", hint=hint
        ) from err
    os.close(fd)
    Path(probe).unlink(missing_ok=True)


def marker_motion_options(profile_help: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """The options of a command that moves the transmitter in front of a marker: the transmitter
    profile (``profile_path``), its ``--set`` overrides (``settings``) and ``--robot``."""

    def decorate(func: Callable[..., Any]) -> Callable[..., Any]:
        func = click.option(
            "--robot", help="The receiver whose marker is in view (default: [sim] receiver)."
        )(func)
        func = click.option(
            "--set", "settings", multiple=True, help="FIELD=VALUE override of the profile."
        )(func)
        return click.option(
            "--profile", "profile_path", required=True, envvar="TROPHA_TRANSMITTER",
            type=click.Path(dir_okay=False, path_type=Path), help=profile_help,
        )(func)  # fmt: skip

    return decorate
