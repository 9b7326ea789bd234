"""The coil pair's degrees of freedom, and a pose of the pair: the rig's own coordinates.

The stage driver maps them onto controller axes (``tropha_cli.hw.stage_config``), the rig
simulator computes the coupling at them, sweeps and results are written in them.
"""

from __future__ import annotations

DOFS = ("lateral_mm", "yaw_deg", "gap_mm")  # the three degrees of freedom of the coil pair
DOF_KEYS = {"lateral": "lateral_mm", "yaw": "yaw_deg", "gap": "gap_mm"}  # profile name -> dof


Pose = dict[str, float]  # dof name (``lateral_mm``, ``yaw_deg``, ``gap_mm``) -> value


def dof_unit(dof: str) -> str:
    """``mm`` or ``deg``: the unit a dof's name ends with."""
    return dof.rsplit("_", 1)[1]
