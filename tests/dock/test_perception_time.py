"""The marker detection's time budget in the simulated world and in replay: perception takes no
time there, so the budget picks the detector's stages by their cost alone and a busy host
changes nothing; a replay honours a search the logged run had cut short."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

from tropha_cli.bank.features import to_gray8
from tropha_cli.dock.run.runner import NO_TIME
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.sim.world import docking_world as world
from tropha_cli.vision.marker import parse_marker_spec, search_marker


def _busy_clock():
    """A host so loaded that each look at the clock finds 50 ms gone."""
    ticks = itertools.count()
    return lambda: next(ticks) * 0.05


def test_a_busy_host_cuts_the_search_short_and_no_time_does_not() -> None:
    # 0.52 m from the docking pose, turned 11 deg: the marker is small; only the
    # full-resolution search finds it, and a busy host's clock leaves it no time.
    receiver = world.build_receiver("R1")
    pose = world.dock_pose(receiver, 0.52).compose(Pose2D(0.0, 0.0, math.radians(11.46)))
    gray = to_gray8(world.DockingWorld(receiver, Pose2D(), pose).read().image)
    spec = parse_marker_spec(world.MARKER_SPEC)
    busy = search_marker(gray, spec, timeout_ms=80.0, clock=_busy_clock())
    assert busy.detection is None and busy.timed_out
    calm = search_marker(gray, spec, timeout_ms=80.0, clock=NO_TIME)
    assert calm.detection is not None
    again = search_marker(gray, spec, timeout_ms=80.0, clock=NO_TIME)
    assert again.detection is not None
    assert (again.detection.corners_px == calm.detection.corners_px).all()


def test_a_replay_honours_a_search_the_log_had_cut_short(sim_world: Path) -> None:
    from dataclasses import replace

    from tropha_cli.dock.procedure import machine as proc
    from tropha_cli.dock.run.inputs import DockInputs
    from tropha_cli.dock.run.runner import Perception

    inputs = DockInputs.from_world(sim_world)
    config = proc.ProcedureConfig()
    context = inputs.context(config)
    kind = next(k for k in context.receivers if k.name == "R1")
    state = proc.State(context, receiver=kind)
    receiver = world.build_receiver("R1")
    frame = world.DockingWorld(receiver, Pose2D(), world.dock_pose(receiver, 0.3)).read()
    perception = Perception.of(inputs.matcher(), config, NO_TIME)
    seen = perception.observe(context, state, "marker", frame, Pose2D())
    assert isinstance(seen, proc.MarkerSeen) and seen.marker.found  # in plain view
    logged = replace(perception, cut_short_in_log=lambda: True)
    again = logged.observe(context, state, "marker", frame, Pose2D())
    assert isinstance(again, proc.MarkerSeen)
    assert not again.marker.found and again.marker.timed_out  # as the logged run saw it
