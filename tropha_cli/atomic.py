"""Atomic file writes: a half-written file never replaces a good one."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tropha_cli.errors import DataError


@contextmanager
def atomic_write(
    path: Path, mode: str = "wb", *, what: str = "file", option: str = "-o"
) -> Iterator[Any]:
    """Open ``path`` for writing through a temporary file that replaces it only on success.

    An OS error (no space, no permission, a folder in the way) becomes a DataError that names
    ``what`` is written and the ``option`` that chose the path.
    """
    path = Path(path)
    try:
        with _replacing(path, mode) as handle:
            yield handle
    except OSError as err:
        raise DataError(
            f"cannot write {what} {path}: {err.strerror or err}",
            hint=f"give {option} a file path in a writable folder",
        ) from err


@contextmanager
def _replacing(path: Path, mode: str) -> Iterator[Any]:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # mkstemp makes the file private (0600); give it the mode a plain open() would have.
        os.chmod(tmp, _mode_of_new_file())
        with os.fdopen(fd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _mode_of_new_file() -> int:
    """0666 less the process umask, as for a file made by open()."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask
