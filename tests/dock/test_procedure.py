"""The docking procedure's state machine, stepped with hand-made observations (no images)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.procedure.perception import ReceiverSighting
from tropha_cli.dock.procedure.receivers import ReceiverType, Transmitter
from tropha_cli.dock.procedure.reference import DockReference
from tropha_cli.estimate.viewpoint import FIXED_WEIGHT_CUES, ViewCues
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.vision.camera import CameraModel
from tropha_cli.vision.marker import MarkerPose

CAMERA = CameraModel.from_fov(640, 480, 600.0)
MOUNT = CameraMount(x_m=-0.1, z_m=0.25)
N_VIEWS = 8
ORIGIN = Pose2D()


def _context(**config: object) -> proc.Context:
    ref = DockReference(np.eye(4), "chessboard:5x4:20", MOUNT, CAMERA)
    receivers = tuple(
        ReceiverType(name, i, 90.0, (0.15, 0.0), 1.2, 330.0, ref)
        for i, name in enumerate(["A", "B"])
    )
    return proc.Context(
        receivers,
        tuple(float(a) for a in range(0, 360, 45)),
        Transmitter(CAMERA, MOUNT, 0.18, 0.005),
        replace(proc.ProcedureConfig(), **config),  # type: ignore[arg-type]
    )


def _sighting(t_s: float, inliers: np.ndarray, centre=(1.0, 0.0), odometry=ORIGIN) -> proc.Sighting:
    lik = inliers.astype(float) + 1.0
    return proc.Sighting(int(t_s * 1e9), odometry, ReceiverSighting(lik, inliers, 500, centre))


def _flat(value: int) -> np.ndarray:
    return np.full((2, N_VIEWS), value)


def _peaked(robot: int, view: int, value: int, rest: int = 2) -> np.ndarray:
    out = _flat(rest)
    out[robot, view] = value
    return out


def test_a_flat_view_orbits_and_a_full_turn_fails_recognition() -> None:
    state, cmd = proc.start(_context())
    assert isinstance(cmd, proc.Look) and cmd.target == "receiver"
    moves = 0
    t = 0.0
    while True:
        state, cmd = proc.step(state, _sighting(t, _flat(5)))
        if isinstance(cmd, proc.Finish):
            break
        assert isinstance(cmd, proc.Move) and cmd.phase == proc.IDENTIFY
        moves += 1
        t += 10
        state, cmd = proc.step(state, proc.Moved(int(t * 1e9), Pose2D()))
        assert isinstance(cmd, proc.Look)
    assert cmd.code == "recognition_failed"
    assert moves == 8  # 8 x 45 deg: a full turn, then the ninth view ends it
    assert "full turn" in cmd.message


def test_a_high_degree_of_belief_on_few_inliers_is_not_accepted() -> None:
    # One state with 8 inliers and the rest with 0: DoB 9, but too little evidence.
    state, _ = proc.start(_context(min_inliers=12, min_views=1, min_side_odds=0))
    state, cmd = proc.step(state, _sighting(0, _peaked(0, 2, 8, rest=0)))
    assert isinstance(cmd, proc.Move) and cmd.phase == proc.IDENTIFY
    assert state.estimate is not None and not state.estimate.accepted
    assert "only 8 inliers" in cmd.reason


def test_a_clear_first_view_is_confirmed_from_the_next_one() -> None:
    state, _ = proc.start(_context())  # min_views 2, the default
    state, cmd = proc.step(state, _sighting(0, _peaked(0, 0, 60)))
    assert isinstance(cmd, proc.Move) and cmd.phase == proc.IDENTIFY
    assert state.estimate is not None and not state.estimate.accepted
    assert "confirmed from another view (1 of 2)" in cmd.reason
    state, cmd = proc.step(state, proc.Moved(int(1e9), ORIGIN))
    assert isinstance(cmd, proc.Look)
    state, cmd = proc.step(state, _sighting(2, _peaked(0, 1, 60)))  # one view on, as predicted
    assert state.estimate is not None and state.estimate.accepted and state.estimate.robot == "A"
    assert state.phase == proc.COIL_SIDE


def test_a_receiver_alike_from_two_sides_orbits_until_one_side_wins() -> None:
    # A at view 0 with 30 inliers and at view 4 with 15, in both images: DoB (31/16)^2 = 3.8 after
    # two, but the far side still weighs 258 against 963: (961 + 1 + 1) / (1 + 256 + 1) = 3.7.
    two_sided = _flat(0)
    two_sided[0, [0, 4]] = [30, 15]
    state, cmd = proc.start(_context())
    state, cmd = proc.step(state, _sighting(0, two_sided))
    state, cmd = proc.step(state, proc.Moved(int(1e9), ORIGIN))
    state, cmd = proc.step(state, _sighting(2, np.roll(two_sided, 1, axis=1)))
    assert state.estimate is not None and not state.estimate.accepted
    assert state.estimate.degree_of_belief == pytest.approx(
        (31 / 16) ** 2, abs=0.01
    )  # blurred moves
    assert isinstance(cmd, proc.Move) and cmd.phase == proc.IDENTIFY
    assert "but another side of a receiver still fits; its side 3.7 times" in cmd.reason
    assert "(at least 19)" in cmd.reason
    # Without the test (an older log's settings) the same images are accepted.
    state, _ = proc.start(_context(min_side_odds=0))
    state, _ = proc.step(state, _sighting(0, two_sided))
    state, _ = proc.step(state, proc.Moved(int(1e9), ORIGIN))
    state, cmd = proc.step(state, _sighting(2, np.roll(two_sided, 1, axis=1)))
    assert state.estimate is not None and state.estimate.accepted


def test_a_log_without_min_views_or_fuse_views_replays_with_the_old_rules() -> None:
    data = proc.ProcedureConfig().to_json()
    assert data["min_views"] == 2 and data["fuse_views"] is True and data["view_side_mean"]
    del data["min_views"], data["fuse_views"], data["view_cues"], data["settle_views"]
    del data["min_side_odds"], data["ransac"], data["view_side_mean"]
    old = proc.ProcedureConfig.from_json(data)
    assert old.min_views == 1 and not old.fuse_views and not old.settle_views
    assert not old.view_side_mean
    assert old.min_side_odds == 0.0 and old.ransac == "ransac"
    with pytest.raises(ValueError, match="setting ransac must be one of ransac, usac_fast"):
        proc.ProcedureConfig.from_json({**data, "ransac": "magsac"})
    assert old.view_cues == FIXED_WEIGHT_CUES and old.view_cues.half_inliers is None


def test_the_viewpoint_is_the_side_mean_unless_the_log_predates_it() -> None:
    """Two images of robot A between two bank views, one orbit step (one view) apart: the filter
    holds the nearer view, whose offset is clipped at +22.5; the next view reads 15 deg short
    of itself and holds some of the posterior, so the side mean lies past the midpoint. A log
    from before the setting keeps the best state's own viewpoint."""
    inliers = _peaked(0, 1, 30)
    inliers[0, 2] = 24
    offsets = np.zeros((2, N_VIEWS))
    offsets[0, 1], offsets[0, 2] = 22.5, -15.0

    def view_deg(**config: object) -> float:
        state, _ = proc.start(_context(min_side_odds=0, **config))
        for k in range(2):  # the second image after one orbit step: every state one view on
            seen = np.roll(inliers, k, axis=1)
            sighting = ReceiverSighting(
                seen.astype(float) + 1.0, seen, 500, (1.0, 0.0), np.roll(offsets, k, axis=1)
            )
            state, cmd = proc.step(state, proc.Sighting(int(k * 20e9), ORIGIN, sighting))
            if k == 0:
                assert isinstance(cmd, proc.Move)
                state, _ = proc.step(state, proc.Moved(int(10e9), ORIGIN))
        assert state.estimate is not None and state.estimate.view_index == 2
        return state.estimate.view_deg

    assert 90.0 + 22.5 < view_deg() < 135.0 - 15.0
    assert view_deg(view_side_mean=False) == pytest.approx(90.0 + 22.5)


def test_the_view_cues_travel_with_the_settings() -> None:
    cues = ViewCues(score_spread_deg=12.0, shift_per_deg=0.02, half_inliers=7.0, settled_deg=5.0)
    data = json.loads(json.dumps(proc.ProcedureConfig(view_cues=cues).to_json()))
    assert proc.ProcedureConfig.from_json(data).view_cues == cues
    data["view_cues"]["shift_per_deg"] = "fast"
    with pytest.raises(ValueError, match="view_cues.shift_per_deg must be a number"):
        proc.ProcedureConfig.from_json(data)


def test_the_cues_say_when_the_images_settle_the_viewpoint() -> None:
    # Offsets 18 deg apart: a spread of 9 deg, settled today (10 deg), not by the older cues (8).
    _, cmd = _views_with_offsets((-2.0, 16.0))
    assert isinstance(cmd, proc.Move) and "(the images agree within 9 deg)" in cmd.reason
    # (the older cues come with the older acceptance, on the degree of belief alone)
    _, cmd = _views_with_offsets((-2.0, 16.0), view_cues=FIXED_WEIGHT_CUES, settle_views=False)
    assert (
        isinstance(cmd, proc.Move) and "(not settled: the images disagree by 9 deg)" in cmd.reason
    )


def _views_with_offsets(
    offsets_deg: tuple[float, ...], **config: object
) -> tuple[proc.State, proc.Command]:
    """Robot A at views 0, 1, 2, ... in turn, the images putting the camera ``offsets_deg`` past
    them; stops early if the procedure accepts."""
    state, cmd = proc.start(_context(**config))
    for k, offset_deg in enumerate(offsets_deg):
        sighting = _sighting(2.0 * k, _peaked(0, k % N_VIEWS, 60))
        offsets = np.full((2, N_VIEWS), offset_deg)
        sighting = replace(sighting, receiver=replace(sighting.receiver, view_offset_deg=offsets))
        state, cmd = proc.step(state, sighting)
        if state.phase != proc.IDENTIFY or k == len(offsets_deg) - 1:
            break
        state, cmd = proc.step(state, proc.Moved(int((2.0 * k + 1) * 1e9), ORIGIN))
    return state, cmd


def test_the_viewpoint_is_fused_over_the_orbit_and_its_agreement_reported() -> None:
    state, cmd = _views_with_offsets((4.0, 10.0))
    est = state.estimate
    assert est is not None and est.accepted and est.view_index == 1
    # Both images weigh the state 61: the mean 7 deg past view 1, each 3 deg from it.
    assert est.view_deg == pytest.approx(45.0 + 7.0)
    assert est.view_spread_deg == pytest.approx(3.0)
    assert (
        isinstance(cmd, proc.Move)
        and "seen from 52 deg (the images agree within 3 deg)" in cmd.reason
    )


def test_images_that_disagree_on_the_viewpoint_are_confirmed_from_another_view() -> None:
    # Images 26 deg apart: the type is clear, the viewpoint is not; one more view agrees.
    state, cmd = _views_with_offsets((-10.0, 16.0))
    assert state.estimate is not None and not state.estimate.accepted
    assert state.estimate.view_spread_deg == pytest.approx(13.0)
    assert isinstance(cmd, proc.Move) and cmd.phase == proc.IDENTIFY
    assert "to be settled from another view (the images disagree by 13 deg)" in cmd.reason
    state, cmd = _views_with_offsets((-10.0, 16.0, 3.0))  # mean 3, spread 10.6 deg: not yet
    assert state.phase == proc.IDENTIFY
    state, cmd = _views_with_offsets((-10.0, 16.0, 3.0, 3.0))  # spread 9.2 deg: settled
    assert state.estimate is not None and state.estimate.accepted
    assert isinstance(cmd, proc.Move) and "(the images agree within 9 deg)" in cmd.reason
    # On the degree of belief alone (a log from before settle_views): accepted at once.
    state, cmd = _views_with_offsets((-10.0, 16.0), settle_views=False)
    assert state.estimate is not None and state.estimate.accepted
    assert isinstance(cmd, proc.Move)
    assert "seen from 48 deg (not settled: the images disagree by 13 deg)" in cmd.reason


def test_a_viewpoint_that_never_settles_is_accepted_at_the_last_view_of_the_turn() -> None:
    # Offsets alternating 40 deg apart never settle; the ninth view (the full turn) accepts.
    state, cmd = _views_with_offsets((-20.0, 20.0) * 5)
    assert state.estimate is not None and state.estimate.accepted
    assert state.views_fused == 9
    assert isinstance(cmd, proc.Move) and cmd.phase == proc.COIL_SIDE
    assert "(not settled: the images disagree by 20 deg)" in cmd.reason


def test_an_older_log_takes_the_accepted_images_own_viewpoint() -> None:
    state, cmd = _views_with_offsets((4.0, 10.0), fuse_views=False)
    est = state.estimate
    assert est is not None and est.view_deg == pytest.approx(45.0 + 10.0)
    assert math.isnan(est.view_spread_deg)
    assert isinstance(cmd, proc.Move)
    assert "accepted A seen from 55 deg; coil side" in cmd.reason  # the reason as it was logged


def test_a_malformed_fuse_views_setting_is_refused() -> None:
    data = {**proc.ProcedureConfig().to_json(), "fuse_views": "false"}
    with pytest.raises(ValueError, match="fuse_views must be true or false"):
        proc.ProcedureConfig.from_json(data)


def test_an_accepted_estimate_goes_round_to_the_coil_side() -> None:
    state, _ = proc.start(_context(min_views=1, min_side_odds=0))
    # Robot A seen from viewpoint 0 (its right side); its coil is at 90: a quarter turn round.
    state, cmd = proc.step(state, _sighting(0, _peaked(0, 0, 60)))
    assert state.estimate is not None and state.estimate.accepted and state.estimate.robot == "A"
    assert state.phase == proc.COIL_SIDE and isinstance(cmd, proc.Move)
    staging = state.route[-1] if state.route else None
    # Two waypoints in all (90 deg in steps of at most 45), the last being the staging pose.
    assert len(state.route) == 1 and staging is not None


def test_marker_search_is_bounded_and_ends_in_marker_not_found() -> None:
    ctx = _context(refine_looks=0, min_views=1, min_side_odds=0)
    state, _ = proc.start(ctx)
    state, cmd = proc.step(state, _sighting(0, _peaked(0, 2, 60)))
    t = 1.0
    while isinstance(cmd, proc.Move):
        state, cmd = proc.step(state, proc.Moved(int(t * 1e9), Pose2D()))
        t += 1
    assert isinstance(cmd, proc.Look) and cmd.target == "marker"
    looks = 0
    while isinstance(cmd, proc.Look):
        looks += 1
        state, cmd = proc.step(
            state, proc.MarkerSeen(int(t * 1e9), Pose2D(), MarkerPose(found=False))
        )
        if isinstance(cmd, proc.Move):
            state, cmd = proc.step(state, proc.Moved(int(t * 1e9), Pose2D()))
        t += 1
    assert isinstance(cmd, proc.Finish) and cmd.code == "marker_not_found"
    assert looks == len(proc.SEARCH_MOVES) + 1
    # The search turns back to where it began.
    assert sum(m.rotate1_rad for m in proc.SEARCH_MOVES) == pytest.approx(0.0)


def _charge_state(**config: object) -> proc.State:
    ctx = _context(**config)
    state = proc.State(ctx, phase=proc.CHARGE, receiver=ctx.receivers[0], last_offset=Pose2D())
    return state


def test_charging_current_confirms_docking() -> None:
    state, cmd = proc.step(_charge_state(), proc.ChargerRead(0, 0.49))
    assert isinstance(cmd, proc.Finish) and cmd.docked


def test_no_current_backs_off_and_retries_then_fails_charge_not_started() -> None:
    state = _charge_state()
    retries = 0
    t = 0.0
    cmd: proc.Command = proc.Charge(proc.CHARGE, "", True, 0.5)
    for _ in range(200):
        if isinstance(cmd, proc.Charge):
            state, cmd = proc.step(state, proc.ChargerRead(int(t * 1e9), 0.0))
        elif isinstance(cmd, proc.Move):
            if cmd.phase == proc.ALIGN and "retry" in cmd.reason:
                retries += 1
            state, cmd = proc.step(state, proc.Moved(int(t * 1e9), Pose2D()))
        elif isinstance(cmd, proc.Look):
            # The alignment finds the coils in place at once: charging is tried again.
            marker = MarkerPose(found=True, camera_T_marker=np.eye(4), reprojection_px=0.1)
            state, cmd = proc.step(state, proc.MarkerSeen(int(t * 1e9), Pose2D(), marker))
        else:
            break
        t += 0.5
    assert isinstance(cmd, proc.Finish) and cmd.code == "charge_not_started"
    assert retries == proc.ProcedureConfig().retries


def test_a_phase_that_takes_too_long_times_out() -> None:
    state, _ = proc.start(_context())
    state, cmd = proc.step(state, _sighting(0, _flat(5)))
    limit = proc.ProcedureConfig().timeouts.identify
    state, cmd = proc.step(state, proc.Moved(int((limit + 1) * 1e9), Pose2D()))
    assert isinstance(cmd, proc.Finish) and cmd.code == "timeout" and cmd.phase == proc.IDENTIFY


def test_settings_survive_their_json() -> None:
    config = replace(proc.ProcedureConfig(), threshold=2.5, retries=1, min_current_a=0.3)
    assert proc.ProcedureConfig.from_json(config.to_json()) == config


def test_commands_carry_their_phase_and_reason() -> None:
    state, cmd = proc.start(_context())
    state, cmd = proc.step(state, _sighting(0, _flat(5)))
    data = cmd.to_json()
    assert (
        data["phase"] == proc.IDENTIFY and data["command"] == "move" and "orbit" in data["reason"]
    )
    assert math.isfinite(data["rotate1_deg"])


def test_an_alignment_that_never_converges_ends_in_alignment_failed() -> None:
    """The marker stays 8 cm off however the base moves (a receiver that slides away): each
    round of alignment moves runs out, backs off, retries, and the run ends alignment_failed."""
    from tropha_cli.dock.procedure.alignment_step import DockState

    ctx = _context()
    receiver = ctx.receivers[0]
    cfg = ctx.config
    state = proc.State(
        ctx, phase=proc.ALIGN, receiver=receiver,
        align=DockState.from_reference(receiver.dock, cfg.alignment),
    )  # fmt: skip
    away = np.eye(4)
    away[0, 3] = 0.08  # 8 cm to the camera's right of where the trained marker was
    seen = MarkerPose(found=True, camera_T_marker=away, reprojection_px=0.1)
    cmd: proc.Command = proc.Look(proc.ALIGN, "", "marker")
    retries, t = 0, 0.0
    for _ in range(500):
        t += 0.1
        if isinstance(cmd, proc.Look):
            state, cmd = proc.step(state, proc.MarkerSeen(int(t * 1e9), Pose2D(), seen))
        elif isinstance(cmd, proc.Move):
            retries += "retry" in cmd.reason
            state, cmd = proc.step(state, proc.Moved(int(t * 1e9), Pose2D()))
        else:
            break
    assert isinstance(cmd, proc.Finish) and cmd.code == "alignment_failed", cmd
    assert retries == cfg.retries and f"after {cfg.retries} retries" in cmd.message


# Each phase's own limit, all different: a step that took another phase's would be caught.
OWN_LIMITS = proc.PhaseTimeouts(identify=11.0, coil_side=12.0, marker=13.0, align=14.0, charge=15.0)


@pytest.mark.parametrize("phase", proc.PHASES)
def test_each_phase_times_out_on_its_own_limit(phase: str) -> None:
    ctx = _context(timeouts=OWN_LIMITS)
    limit = OWN_LIMITS.of(phase)
    state = proc.State(ctx, phase=phase, phase_start_ns=0, receiver=ctx.receivers[0])
    late = int((limit + 0.5) * 1e9)
    obs = proc.ChargerRead(late, 0.0) if phase == proc.CHARGE else proc.Moved(late, Pose2D())
    _, cmd = proc.step(state, obs)
    assert isinstance(cmd, proc.Finish) and cmd.code == "timeout" and cmd.phase == phase
    assert cmd.message == f"phase {phase} took longer than {limit:g} s"


def test_a_phase_within_its_limit_goes_on() -> None:
    ctx = _context(timeouts=OWN_LIMITS)
    state = proc.State(ctx, phase=proc.IDENTIFY, phase_start_ns=0)
    _, cmd = proc.step(state, proc.Moved(int(10.5e9), Pose2D()))  # 10.5 s of identify's 11
    assert isinstance(cmd, proc.Look)


def _executed(plan) -> Pose2D:
    """Where a rotate / go-straight / rotate plan takes a base that starts at the origin."""
    from tropha_cli.geometry.motion import rotate, straight

    return rotate(straight(rotate(Pose2D(), plan.rotate1_rad), plan.straight_m), plan.rotate2_rad)


@pytest.mark.parametrize("offset", [Pose2D(0.02, -0.01, 0.05), None])
def test_a_retry_backs_off_to_the_staging_pose_and_starts_the_alignment_again(offset) -> None:
    """No current: the charger off, then back to the staging pose behind the last measured
    docking pose (driving backwards), or straight back when no offset was measured (as after a
    current-seeking search that found nothing: here without one)."""
    from tropha_cli.dock.procedure.current_seek import SeekConfig

    ctx = _context(seek=SeekConfig(moves=0))
    state = proc.State(ctx, phase=proc.CHARGE, receiver=ctx.receivers[0], last_offset=offset,
                       phase_start_ns=0)  # fmt: skip
    cmd: proc.Command = proc.Charge(proc.CHARGE, "", True, 0.5)
    t = 0.0
    while not (isinstance(cmd, proc.Move) and "retry" in cmd.reason):
        t += 0.5
        assert isinstance(cmd, proc.Charge)
        state, cmd = proc.step(state, proc.ChargerRead(int(t * 1e9), 0.0))
    reached = _executed(cmd.plan)
    if offset is None:
        assert cmd.plan == proc.BLIND_BACKOFF
    else:
        staging = offset.compose(Pose2D(-ctx.config.staging_m, 0.0, 0.0))
        assert reached.x_m == pytest.approx(staging.x_m, abs=1e-9)
        assert reached.y_m == pytest.approx(staging.y_m, abs=1e-9)
        assert reached.theta_rad == pytest.approx(staging.theta_rad, abs=1e-9)
        assert cmd.plan.straight_m < 0  # backwards: the transmitter faces the receiver
    assert state.phase == proc.ALIGN and state.retries == 1 and state.phase_start_ns is None
    assert not state.backing_off and state.align is not None and state.align.moves == 0
    assert cmd.phase == proc.ALIGN and "retry 1/" in cmd.reason


def test_after_a_search_move_the_marker_is_looked_for_again() -> None:
    ctx = _context()
    state = proc.State(ctx, phase=proc.MARKER, receiver=ctx.receivers[0], phase_start_ns=0)
    _, cmd = proc.step(state, proc.Moved(10**9, Pose2D()))
    assert cmd == proc.Look(proc.MARKER, "look for the marker again", "marker")


def test_a_stop_by_the_runner_keeps_the_phase_it_came_in() -> None:
    state = proc.State(_context(), phase=proc.ALIGN)
    assert proc.stop_with(state, "interrupted", "m") == proc.Finish(proc.ALIGN, "interrupted", "m")


def test_the_charge_phase_waits_for_the_current_then_switches_off() -> None:
    """Below the minimum the charger stays on and the phase waits, up to charge_timeout_s; then
    it is switched off to re-align. The minimum itself is enough. (What follows a current-
    seeking search, or none: here without one; with one, a low current first starts it.)"""
    from tropha_cli.dock.procedure.current_seek import SeekConfig

    _, cmd = proc.step(_charge_state(), proc.ChargerRead(0, 0.1))
    assert isinstance(cmd, proc.Move) and cmd.phase == proc.CHARGE and "probe" in cmd.reason
    cfg = proc.ProcedureConfig()
    state = _charge_state(seek=SeekConfig(moves=0))
    state, cmd = proc.step(state, proc.ChargerRead(0, 0.1))
    assert cmd == proc.Charge(
        proc.CHARGE, "current 0.100 A < 0.45 A: wait", True, cfg.charge_settle_s
    )
    just_in = int((cfg.charge_timeout_s - 0.01) * 1e9)
    state, cmd = proc.step(state, proc.ChargerRead(just_in, 0.1))
    assert isinstance(cmd, proc.Charge) and cmd.enable  # still within the time
    late = int((cfg.charge_timeout_s + 0.01) * 1e9)
    off_state, cmd = proc.step(state, proc.ChargerRead(late, 0.1))
    assert isinstance(cmd, proc.Charge) and not cmd.enable and cmd.wait_s == 0.0
    assert "switch off and re-align" in cmd.reason and off_state.backing_off
    _, cmd = proc.step(state, proc.ChargerRead(late, cfg.min_current_a))  # exactly the minimum
    assert isinstance(cmd, proc.Finish) and cmd.docked


def test_the_alignment_counts_its_moves_and_its_time_starts_at_the_marker() -> None:
    """Each alignment move counts once (the figures' 'moves'), and the align phase's time limit
    runs from the first sight of the marker, with the configured alignment settings."""
    from tropha_cli.dock.procedure.alignment_step import DockConfig

    alignment = replace(proc.ProcedureConfig().alignment, max_moves=2)
    ctx = _context(alignment=alignment)
    state = proc.State(ctx, phase=proc.MARKER, receiver=ctx.receivers[0], phase_start_ns=0)
    away = np.eye(4)
    away[0, 3] = 0.08
    seen = MarkerPose(found=True, camera_T_marker=away, reprojection_px=0.1)
    state, cmd = proc.step(state, proc.MarkerSeen(int(5e9), Pose2D(), seen))
    assert state.phase == proc.ALIGN and state.phase_start_ns == int(5e9)
    assert isinstance(state.align.config, DockConfig) and state.align.config.max_moves == 2
    moves = 0
    t = 5.0
    while isinstance(cmd, proc.Move) and "retry" not in cmd.reason:
        moves += 1
        assert state.alignment_moves == moves
        t += 0.1
        state, cmd = proc.step(state, proc.Moved(int(t * 1e9), Pose2D()))
        state, cmd = proc.step(state, proc.MarkerSeen(int(t * 1e9), Pose2D(), seen))
    assert moves == 2  # max_moves, then the retry
