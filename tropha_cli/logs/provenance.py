"""What made a log: the versions of tropha, Python and the libraries its decisions depend on.

Recorded in every docking log (metadata ``tropha.versions``) so that a replay on another machine
can say what differs when its numbers do (``tropha dock --replay`` prints both when they differ).
"""

from __future__ import annotations

import platform
from collections.abc import Mapping
from importlib import metadata

# The distributions whose code reads and writes the log; numpy and OpenCV, whose arithmetic
# reaches every decision, report their own version (OpenCV comes as one of several wheels).
LIBRARIES = {"mcap": "mcap", "mcap_ros2": "mcap-ros2-support"}


def _version(distribution: str) -> str:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return "not installed"


def versions() -> dict[str, str]:
    """This process's versions, as a log's ``tropha.versions`` record holds them."""
    import cv2
    import numpy

    from tropha_cli import __version__

    out = {
        "tropha": __version__,
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "opencv": cv2.__version__,
    }
    out.update({name: _version(dist) for name, dist in LIBRARIES.items()})
    out["platform"] = f"{platform.system()} {platform.machine()}"
    return out


def differences(logged: Mapping[str, str]) -> list[tuple[str, str, str]]:
    """(name, logged, here) for each version that differs from this process's; [] for a log
    that recorded none (written before tropha kept them)."""
    if not logged:
        return []
    here = versions()
    return [
        (name, logged.get(name, "unknown"), value)
        for name, value in here.items()
        if logged.get(name, "unknown") != value
    ]
