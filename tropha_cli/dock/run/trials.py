"""Seeded docking trials in the simulated world, and their summary.

A trial: a random receiver type and pose, the transmitter 0.5-1.5 m away at any bearing,
facing it; the procedure runs through the runner on the world as on a robot. The summary's
misalignment is the TRUE one between the coils at the end, from the world.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tropha_cli.bank.scoring import BankMatcher
from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.run.inputs import DockInputs
from tropha_cli.dock.run.outcome import DockOutcome
from tropha_cli.dock.run.runner import NO_TIME, Perception, Recorder, Robot, run
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.sim.world import docking_world as world
from tropha_cli.sim.world.errors import NO_ERRORS, NO_SPREAD, ErrorSpread, RobotErrors
from tropha_cli.vision.camera import CameraModel

NO_FAULTS = world.Faults()
FAULT_KINDS = ("marker-covered", "dead-charger", "push-20mm", "camera-dead")


def faults_named(kinds: Iterable[str]) -> world.Faults:
    """The world's Faults of these ``--fault`` names (FAULT_KINDS)."""
    kinds = set(kinds)
    return world.Faults(
        marker_covered="marker-covered" in kinds,
        dead_charger="dead-charger" in kinds,
        push_after_align_m=0.020 if "push-20mm" in kinds else 0.0,
        camera_dead="camera-dead" in kinds,
    )


@dataclass(frozen=True)
class TrialSpec:
    """One trial's draw: receiver type and pose, start pose, seed, faults."""

    index: int
    seed: int
    receiver: str
    receiver_pose: Pose2D
    start: Pose2D
    faults: world.Faults = NO_FAULTS
    errors: RobotErrors = NO_ERRORS  # how the robot differs from its files (sim.world.errors)
    # The robot calibrates its camera mount (the motions of `dock calibrate-mount`, in front
    # of its receiver's marker) before the trial, and docks with what it measured.
    calibrate_mount: bool = False

    @property
    def start_distance_m(self) -> float:
        return math.hypot(
            self.start.x_m - self.receiver_pose.x_m, self.start.y_m - self.receiver_pose.y_m
        )


def draw_trials(
    count: int,
    seed: int,
    names: tuple[str, ...],
    start_distance_m: tuple[float, float] = (0.5, 1.5),
    faults: world.Faults = NO_FAULTS,
    start_view_deg: float | None = None,
    errors: RobotErrors = NO_ERRORS,
    spread: ErrorSpread = NO_SPREAD,
    calibrate_mount: bool = False,
) -> list[TrialSpec]:
    """``count`` trials drawn from one seed (trial i is the same whatever ``count`` is); each
    trial's errors are ``errors``, or drawn around them within ``spread`` (its own stream, so
    the receivers and start poses do not change with the spread)."""
    out = []
    for i in range(count):
        rng = np.random.default_rng([seed, i])
        name, receiver_pose, start = world.random_trial(
            rng, names, start_distance_m, start_view_deg
        )
        drawn = spread.draw(errors, np.random.default_rng([seed, i, 7])) if spread.any else errors
        out.append(
            TrialSpec(
                i, seed * 100_003 + i, name, receiver_pose, start, faults, drawn, calibrate_mount
            )
        )
    return out


def believed(context: proc.Context, spec: TrialSpec) -> tuple[proc.Context, str]:
    """The context a robot with the trial's errors docks with: the camera file's intrinsics off
    by them, and dock references trained as a user trains them, with the real camera at the
    docking pose, its marker measured with the camera file and stored with the mount file (or,
    with ``refs_before_error``, the world's references, trained before the mount moved); with
    ``calibrate_mount``, the mount it measured for itself (``self_calibrated_mount``), and
    what that calibration gave ('' when none was asked)."""
    from tropha_cli.dock.procedure.alignment import train_reference

    errors = spec.errors
    if (
        errors.focal_scale == 1.0
        and errors.centre_shift_px == (0.0, 0.0)
        and not (errors.mount_yaw_deg or errors.mount_x_mm or errors.mount_y_mm)
        and not spec.calibrate_mount
    ):
        return context, ""
    tx = context.transmitter
    camera = errors.believed_camera(tx.camera)
    calibration = ""
    if spec.calibrate_mount:
        mount, calibration = self_calibrated_mount(spec, tx.mount, camera)
        tx = replace(tx, mount=mount)
    if errors.refs_before_error:  # trained at set-up, before the mount moved: the world's own
        return replace(context, transmitter=replace(tx, camera=camera)), calibration
    receivers = []
    for kind in context.receivers:
        receiver = world.build_receiver(kind.name)
        at_dock = world.DockingWorld(
            receiver, Pose2D(), world.dock_pose(receiver), mount=errors.true_mount(tx.mount)
        ).read()
        gray = cv2.cvtColor(at_dock.image, cv2.COLOR_BGR2GRAY)
        ref, _ = train_reference(gray, world.MARKER_SPEC, camera, tx.mount, f"{kind.name} dock")
        receivers.append(replace(kind, dock=ref))
    context = replace(context, receivers=tuple(receivers), transmitter=replace(tx, camera=camera))
    return context, calibration


def run_trial(
    spec: TrialSpec,
    context: proc.Context,
    matcher: BankMatcher,
    recorder: Recorder | None = None,
    on_command: Any = None,
    on_world: Callable[[world.DockingWorld], None] | None = None,
    *,
    robot_context: proc.Context | None = None,
    calibration: str = "",
) -> DockOutcome:
    """Run one trial to its end in the world of ``context``; its outcome holds the world as
    it was left.

    on_world: called with the world before the run (for a trace that shows the truth).
    robot_context, calibration: what the robot believes and what its mount calibration gave
    (``believed``: its errors make them), when the caller has them already (``logged_trial``,
    which logs them).
    """
    if robot_context is None:
        robot_context, calibration = believed(context, spec)
    receiver = world.build_receiver(spec.receiver)
    start = spec.start
    if context.config.undock_only:  # a robot left docked (and charging) at this receiver
        start = spec.receiver_pose.compose(world.dock_pose(receiver))
    sim = _world(spec, receiver, spec.receiver_pose, start, context.transmitter.mount)
    sim.charging = context.config.undock_only
    if on_world is not None:
        on_world(sim)
    devices = Robot(base=sim, camera=sim, charger=sim, clock=sim)
    perception = Perception.of(
        matcher, context.config, NO_TIME
    )  # the world's perception is instant
    run_result = run(robot_context, devices, perception, recorder, on_command=on_command)
    return DockOutcome.of(
        run_result, trial=spec, misalignment=sim.coil_misalignment(), world=sim,
        mount_calibration=calibration or None,
    )  # fmt: skip


def _world(
    spec: TrialSpec, receiver: world.Receiver, receiver_pose: Pose2D, start: Pose2D,
    file_mount: CameraMount,
) -> world.DockingWorld:  # fmt: skip
    """The trial's world, as the robot with its errors really is (``file_mount``: the mount
    its mount file states)."""
    e = spec.errors
    return world.DockingWorld(
        receiver, receiver_pose, start, spec.seed, spec.faults,
        mount=e.true_mount(file_mount), turn_scale=e.turn_scale,
        distance_scale=e.distance_scale, bend_rad_per_m=e.bend_rad_per_m,
        noise_sigma=e.noise_sigma, gain=e.gain, offset=e.offset, marker_hidden=e.marker_hidden,
    )  # fmt: skip


# Where the robot calibrates its mount: as close to the marker as `dock calibrate-mount` allows
# (0.3-0.6 m), since the marker's depth noise grows with the square of the distance and is what
# limits the mount's x (along the robot). Measured on 14 trials with a random 2 deg / 10 mm
# mount error: from 0.3 m the x comes back within 2.4 mm (sd 1.0), from 0.4 m within 6.4 mm.
SELF_CALIBRATION_STANDOFF_M = 0.3
MOUNT_MEASURED = "measured"


def self_calibrated_mount(
    spec: TrialSpec, file_mount: CameraMount, camera: CameraModel
) -> tuple[CameraMount, str]:
    """The mount the trial's robot measures for itself: the motions of ``dock calibrate-mount``
    from SELF_CALIBRATION_STANDOFF_M in front of its receiver's marker, seen with the camera
    it believes; its height kept from the mount file. A calibration that fails (the marker
    lost in a motion) leaves the mount file's mount, as a user would; the text with it says
    which (``MOUNT_MEASURED`` or why it failed), for the trial's result and log."""
    from tropha_cli.dock.calibration.mount import calibrate_mount, observe_marker_motions
    from tropha_cli.errors import DataError
    from tropha_cli.vision.marker import parse_marker_spec

    receiver = world.build_receiver(spec.receiver)
    staging = world.dock_pose(receiver, SELF_CALIBRATION_STANDOFF_M)
    sim = _world(replace(spec, faults=NO_FAULTS), receiver, Pose2D(), staging, file_mount)
    marker = parse_marker_spec(world.MARKER_SPEC)
    try:
        observations = observe_marker_motions(sim, sim, marker, camera)
        return calibrate_mount(observations, file_mount.z_m).mount, MOUNT_MEASURED
    except DataError as e:
        return file_mount, f"failed, docked with the mount file's mount: {e.message}"


def summarise(results: list[DockOutcome], wall_s: float) -> dict[str, Any]:
    """The summary object of ``tropha dock --sim --json`` (README, docking)."""
    n = len(results)
    docked = [r for r in results if r.docked]
    recognised = [r.recognition_correct for r in results if r.recognition_correct is not None]
    failures: dict[str, int] = {}
    for r in results:
        if not r.docked:
            failures[r.code] = failures.get(r.code, 0) + 1

    def pct(values: list[float], q: float) -> float | None:
        return float(np.percentile(values, q)) if values else None

    # A live run on real hardware has no truth: it has no misalignment and is left out.
    known = [r.misalignment for r in docked if r.misalignment is not None]
    lateral = [abs(m.lateral_m) * 1000 for m in known]
    yaw = [abs(math.degrees(m.yaw_rad)) for m in known]
    gap = [m.gap_m * 1000 for m in known]
    return {
        "trials": n,
        "success_rate": len(docked) / n if n else 0.0,
        "recognition_accuracy": (sum(recognised) / len(recognised)) if recognised else None,
        "final_misalignment": {
            "lateral_mm_p95": pct(lateral, 95),
            "yaw_deg_p95": pct(yaw, 95),
            "gap_mm_median": pct(gap, 50),
        },
        "charging_current_a_median": pct([r.current_a for r in docked], 50),
        "charging_current_a_min": min((r.current_a for r in docked), default=None),
        "moves_median": pct([float(r.alignment_moves) for r in results], 50),
        "sim_time_s_median": pct([r.duration_s for r in results], 50),
        "failures": failures,
        # Trials whose own mount calibration failed (they docked with the mount file's)
        "mount_calibrations_failed": sum(
            1 for r in results if r.mount_calibration not in (None, MOUNT_MEASURED)
        ),
        "wall_s": wall_s,
    }


# -- many trials, in parallel --------------------------------------------------------------
_WORKER: dict[str, Any] = {}


def logged_trial(
    spec: TrialSpec,
    inputs: DockInputs,
    context: proc.Context,
    log_path: Path | None,
    recorder: Recorder | None = None,
    on_world: Callable[[world.DockingWorld], None] | None = None,
) -> DockOutcome:
    """``run_trial``, writing the run to ``log_path`` (MCAP) when one is given."""
    matcher = inputs.matcher()
    if log_path is None:
        return run_trial(spec, context, matcher, recorder, on_world=on_world)
    from tropha_cli.dock.run.dock_log import run_log
    from tropha_cli.dock.run.runner import Recorders

    holder: dict[str, world.DockingWorld] = {}

    def keep(w: world.DockingWorld) -> None:
        holder["world"] = w
        if on_world is not None:
            on_world(w)

    def truth() -> tuple[Pose2D, Pose2D]:
        w = holder["world"]
        return w.transmitter_pose, w.receiver_pose

    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        # The log holds what the robot believed (its camera file, its references), which a
        # robot with errors trains and calibrates for itself: a replay must see those.
        robot_context, calibration = believed(context, spec)
        run_info = {"mode": "sim", "seed": spec.seed, "trial": spec.index,
                    "receiver": spec.receiver,
                    "errors": json.dumps(spec.errors.to_json(), sort_keys=True),
                    "calibrate_mount": str(spec.calibrate_mount).lower(),
                    "mount_calibration": calibration}  # fmt: skip
        files = _believed_files(inputs, robot_context, Path(tmp))
        with run_log(log_path, robot_context, files, run_info, truth) as log:
            recorders = Recorders(log, recorder)
            return run_trial(
                spec, context, matcher, recorders, on_world=keep, robot_context=robot_context,
                calibration=calibration,
            )  # fmt: skip


def _believed_files(
    inputs: DockInputs, context: proc.Context, folder: Path
) -> dict[str, tuple[Path, str]]:
    """The input files of a run, with the camera file, mount file and dock references its
    context believes written into ``folder`` where they differ from the world's."""
    from tropha_cli.dock.run.files import save_reference
    from tropha_cli.dock.run.inputs import sha256_of
    from tropha_cli.geometry.mount_file import mount_file_text
    from tropha_cli.vision.camera_file import save_camera_file

    files = dict(inputs.files)
    if context.transmitter.camera is not inputs.transmitter.camera:
        path = folder / inputs.files["camera_file"][0].name
        save_camera_file(path, context.transmitter.camera, "opencv")
        files["camera_file"] = (path, sha256_of(path))
    if context.transmitter.mount is not inputs.transmitter.mount:
        path = folder / inputs.files["mount"][0].name
        path.write_text(mount_file_text(context.transmitter.mount), encoding="utf-8")
        files["mount"] = (path, sha256_of(path))
    for kind in context.receivers:
        original = inputs.references.get(kind.name)
        role = f"ref:{kind.name}"
        if original is not None and kind.dock is not original and role in files:
            path = folder / files[role][0].name
            save_reference(path, kind.dock)
            files[role] = (path, sha256_of(path))
    return files


class TrialsInterrupted(KeyboardInterrupt):
    """Ctrl-C ended a run of trials: ``finished`` holds the trials that ran to their end, in
    trial order (the one interrupted is not among them; its log ends with the interruption)."""

    def __init__(self, finished: list[DockOutcome]) -> None:
        super().__init__()
        self.finished = finished


def _init_worker(folder: Path, config: proc.ProcedureConfig, log_dir: Path | None) -> None:
    inputs = DockInputs.from_world(folder)
    _WORKER["inputs"], _WORKER["context"] = inputs, inputs.context(config)
    _WORKER["log_dir"] = log_dir


def _init_pool_worker(folder: Path, config: proc.ProcedureConfig, log_dir: Path | None) -> None:
    import signal

    import cv2

    # Ctrl-C reaches a worker from the terminal (the whole process group) or from the parent
    # (run_trials, when only it was signalled). A trial running then ends as interrupted, with
    # its base stopped and its log closed; an idle worker only takes no further trial.
    signal.signal(signal.SIGINT, _worker_sigint)
    cv2.setNumThreads(1)  # one process per core: OpenCV's own threads would only contend
    _init_worker(folder, config, log_dir)


def _worker_sigint(signum: int, frame: Any) -> None:
    _WORKER["stop"] = True
    if _WORKER.get("busy"):
        raise KeyboardInterrupt


def _run_in_worker(spec: TrialSpec) -> DockOutcome | None:
    """One trial in this process; None when Ctrl-C came before it began."""
    if _WORKER.get("stop"):
        return None
    log_dir = _WORKER["log_dir"]
    log_path = None if log_dir is None else Path(log_dir) / f"trial-{spec.index:04d}.mcap"
    _WORKER["busy"] = True
    try:
        result = logged_trial(spec, _WORKER["inputs"], _WORKER["context"], log_path)
    finally:
        _WORKER["busy"] = False
    return result.without_world()


# How long workers have, after Ctrl-C, to stop their trial and close its log before they are
# terminated: a trial's interruption takes a few ms plus writing the bank into its log.
WORKER_GRACE_S = 0.6


def trial_task(
    spec: TrialSpec, folder: Path, config: proc.ProcedureConfig, log_dir: Path | None
) -> DockOutcome | None:
    """One trial on a worker of a Dask cluster (``fleet.run_all``): the world's inputs loaded
    once per worker process, as the process pool's initializer does."""
    key = (str(folder), config, None if log_dir is None else str(log_dir))
    if _WORKER.get("key") != key:
        _init_worker(folder, config, log_dir)
        _WORKER["key"] = key
    return _run_in_worker(spec)


def run_trials(
    folder: Path,
    specs: list[TrialSpec],
    config: proc.ProcedureConfig,
    jobs: int,
    on_result: Any = None,
    log_dir: Path | None = None,
    scheduler: str | None = None,
) -> list[DockOutcome]:
    """Run ``specs`` on ``jobs`` processes (1: in this one), or on the Dask cluster at
    ``scheduler`` (``fleet.run_all``); results in trial order.

    Ctrl-C stops at once, on any number of processes: TrialsInterrupted holds the trials that
    finished, no worker process is left, and an interrupted trial's log is closed (readable,
    ending in its ``interrupted`` result).
    """
    if scheduler is not None:
        from tropha_cli.dock.run.fleet import FleetInterrupted, run_all

        try:
            outcomes = run_all(
                trial_task, specs, args=(folder, config, log_dir), scheduler=scheduler,
                on_result=on_result,
            )  # fmt: skip
        except FleetInterrupted as stop:
            raise TrialsInterrupted([r for r in stop.done.values() if r is not None]) from None
        return [r for r in outcomes if r is not None]
    results: list[DockOutcome | None] = [None] * len(specs)

    def finished() -> list[DockOutcome]:
        return [r for r in results if r is not None and r.code != proc.INTERRUPTED]

    def take(result: DockOutcome | None) -> None:
        if result is None:
            return
        assert result.trial is not None
        results[result.trial.index] = result
        if result.code == proc.INTERRUPTED:  # Ctrl-C reached the trial before this process
            raise TrialsInterrupted(finished())
        if on_result is not None:
            on_result(result)

    if jobs <= 1 or len(specs) <= 1:
        try:
            _init_worker(folder, config, log_dir)
            for spec in specs:
                take(_run_in_worker(spec))
        except TrialsInterrupted:
            raise
        except KeyboardInterrupt:
            raise TrialsInterrupted(finished()) from None
        return finished()
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # fork would share the parent's OpenCV threads and state; spawn starts clean workers.
    mp = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        jobs, mp_context=mp, initializer=_init_pool_worker, initargs=(folder, config, log_dir)
    )
    try:
        futures = [pool.submit(_run_in_worker, spec) for spec in specs]
        for future in as_completed(futures):
            take(future.result())
    except KeyboardInterrupt:
        _stop_workers(pool)
        raise TrialsInterrupted(finished()) from None
    pool.shutdown()
    return finished()


def _stop_workers(pool: Any) -> None:
    """Cancel the trials not begun, interrupt the running ones, and leave no process behind."""
    import multiprocessing
    import os
    import signal
    import time

    pool.shutdown(wait=False, cancel_futures=True)
    workers = multiprocessing.active_children()
    for worker in workers:
        if worker.pid is not None:
            try:
                os.kill(worker.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + WORKER_GRACE_S
    for worker in workers:
        worker.join(max(0.0, deadline - time.monotonic()))
    for worker in workers:
        if worker.is_alive():
            worker.terminate()
            worker.join(1.0)
