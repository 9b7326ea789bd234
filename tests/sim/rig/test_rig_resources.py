"""The simulated rig opens its ptys and buses only once nothing can fail, and closes them always."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import pytest
from rig_leak_guard import no_open_ports  # noqa: F401 - autouse fixture
from rig_sim_helpers import sim_profile

from tropha_cli.errors import DataError
from tropha_cli.sim.rig.rig import SimulatedRig


def open_fds() -> int:
    """How many file descriptors this process has open (a pty is two)."""
    return len(os.listdir("/dev/fd"))


@pytest.mark.parametrize("transport", ["virtual", "slcan"])
def test_a_bad_dbc_leaks_no_pty(tmp_path: Path, transport: str) -> None:
    bad = tmp_path / "bad.dbc"
    bad.write_text('BO_ 784 CHG_Command: 4 RIG\n SG_ CHG_Enable 0|1@1+ (1,0) [0|1] "" X\n')
    profile = sim_profile()
    profile = replace(profile, charger=replace(profile.charger, dbc=bad))
    before = open_fds()
    with pytest.raises(DataError, match="bad.dbc does not parse"):
        SimulatedRig(profile, stage=True, charger=True, charger_transport=transport)
    assert open_fds() == before


def test_nothing_is_open_before_start_and_everything_closes_after() -> None:
    before = open_fds()
    rig = SimulatedRig(sim_profile(), stage=True, charger=True, charger_transport="slcan")
    assert open_fds() == before and rig.stage_port is None  # built, not opened
    with rig:
        assert rig.stage_port and rig.can_channel and open_fds() == before + 4  # two ptys
    assert open_fds() == before
    rig.close()  # a second close is harmless


def test_a_failing_start_closes_what_it_opened(monkeypatch: pytest.MonkeyPatch) -> None:
    from tropha_cli.sim.rig import rig as rig_module

    def no_bus(*args: object, **kwargs: object) -> None:
        raise OSError("no virtual bus today")

    monkeypatch.setattr(rig_module, "VirtualBusNode", no_bus)
    before = open_fds()
    rig = SimulatedRig(sim_profile(), stage=True, charger=True, charger_transport="virtual")
    with pytest.raises(OSError, match="no virtual bus"):
        rig.start()
    assert open_fds() == before and rig.grbl_server is None  # the GRBL pty was closed again
