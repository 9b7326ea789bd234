"""Fixtures of the log tests: the real ROS 2 bags."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def bags(real_data: Path) -> Path:
    """The rosbag2 repository's MCAP test bags (shared real data)."""
    return real_data / "mcap" / "rosbag2"
