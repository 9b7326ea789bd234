"""The coil pair's measured tolerance from a rig sweep, as the docking procedure uses it.

``--tolerance-from RUN/`` sets how well the coils must be aligned before charging is tried and
what current counts as charging, from ``tropha rig sweep``'s results of the same coil pair:

- the alignment tolerance is HALF the rig's lateral and yaw tolerance (the reach from the peak
  that keeps the current at the fraction of the peak): the last move after the last
  measurement still has odometry errors, and the receiver may sit a little off when charging;
- the current that confirms charging is that fraction of the rig's peak current.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from tropha_cli.dock.procedure.machine import ProcedureConfig
from tropha_cli.errors import DataError

MARGIN = 0.5  # share of the rig's tolerance the alignment must reach (see the module docstring)
FRACTION = 0.9  # the rig report's default: current >= 90 % of the peak


@dataclass(frozen=True)
class CoilTolerance:
    """A coil pair's tolerance as measured on the rig."""

    lateral_m: float
    yaw_rad: float
    peak_current_a: float
    fraction: float
    source: str

    def apply(self, config: ProcedureConfig) -> ProcedureConfig:
        """``config`` aligning to within MARGIN of this tolerance, charging at the fraction."""
        alignment = replace(
            config.alignment,
            position_tol_m=MARGIN * self.lateral_m,
            heading_tol_rad=MARGIN * self.yaw_rad,
        )
        return replace(
            config, alignment=alignment, min_current_a=self.fraction * self.peak_current_a
        )


def tolerance_from_run(run_dir: Path, fraction: float = FRACTION) -> CoilTolerance:
    """Analyse a rig run folder's results; DataError naming it when it cannot be used."""
    from tropha_cli.rig.results import iter_points, read_results
    from tropha_cli.rig.tolerance import analyse, to_grid

    results = read_results(Path(run_dir))
    try:
        tol = analyse(to_grid(list(iter_points(results))), fraction)
    except ValueError as err:
        raise DataError(
            f"--tolerance-from {run_dir}: {err}",
            hint="give the folder of a finished 'tropha rig sweep' over lateral and yaw",
        ) from None
    lateral_mm, yaw_deg = tol.lateral_tolerance_mm, tol.yaw_tolerance_deg
    if not (lateral_mm > 0 and yaw_deg > 0):
        raise DataError(
            f"--tolerance-from {run_dir}: the measured tolerance is {lateral_mm:g} mm / "
            f"{yaw_deg:g} deg: the coils cannot be aligned well enough to charge",
            hint="sweep a finer grid around the peak with 'tropha rig sweep'",
        )
    return CoilTolerance(
        lateral_mm / 1000, math.radians(yaw_deg), tol.peak_current_a, fraction, str(run_dir)
    )
