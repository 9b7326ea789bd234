"""Build the docking procedure's context from loaded files (a sim world or a robot's profile)."""

from __future__ import annotations

from collections.abc import Mapping

from tropha_cli.bank.model import Bank
from tropha_cli.dock.procedure.machine import Context, ProcedureConfig
from tropha_cli.dock.procedure.receivers import Transmitter, receiver_types
from tropha_cli.dock.procedure.reference import DockReference
from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.vision.camera import CameraModel


def make_context(
    bank: Bank,
    bank_name: str,
    references: Mapping[str, DockReference],
    camera: CameraModel,
    mount: CameraMount,
    coil_x_m: float,
    gap_m: float,
    config: ProcedureConfig,
) -> Context:
    """The procedure's context; DataError when the bank lacks what docking needs."""
    if bank.n_views < 2:
        raise DataError(f"bank {bank_name} has {bank.n_views} viewpoint(s); docking needs a ring")
    receivers = receiver_types(bank, references, bank_name)
    transmitter = Transmitter(camera, mount, coil_x_m, gap_m)
    return Context(tuple(receivers), tuple(bank.angles_deg), transmitter, config)
