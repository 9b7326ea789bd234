"""Rig tests: every test fails if it leaves a bus, port or simulator thread open.

And every test here that reads the shared real data carries the ``realdata`` marker, so that a
missing data set fails it under CI instead of skipping it silently elsewhere.
"""

import pytest
from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture


@pytest.fixture(autouse=True)
def real_data_is_marked(request: pytest.FixtureRequest) -> None:
    """Fail a test that uses ``real_data`` without ``@pytest.mark.realdata``."""
    if "real_data" in request.fixturenames and request.node.get_closest_marker("realdata") is None:
        pytest.fail("this test reads the shared real data: mark it @pytest.mark.realdata")
