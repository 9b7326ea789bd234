"""Rig tests: every test fails if it leaves a bus, port or simulator thread open.

And every test here that reads the shared real data carries the ``realdata`` marker (added if
its author forgot), so that ``-m realdata`` / ``-m "not realdata"`` select what they say.
"""

from pathlib import Path

import pytest
from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture

HERE = Path(__file__).resolve().parent


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark the tests of this folder that use ``real_data`` with ``realdata``."""
    for item in items:
        uses = "real_data" in getattr(item, "fixturenames", ())
        if uses and HERE in Path(str(item.path)).resolve().parents:
            if item.get_closest_marker("realdata") is None:
                item.add_marker(pytest.mark.realdata)
