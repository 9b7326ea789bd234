"""A bag tropha did not write, seen through the procedure's perception (``tropha dock --replay``).

It holds images, maybe odometry, and no decisions: nothing is replayed. Each image goes through
the runner's perception-only mode (``runner.perceive``), as the procedure would score it; the
report lists, per frame, the best (type, viewpoint) and whether a receiver was recognised.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tropha_cli.dock.procedure.machine import ProcedureConfig
from tropha_cli.dock.run.runner import Perception, perceive
from tropha_cli.errors import DataError, InputError
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.vision.budgets import IMAGE_FILE_TIMEOUT_MS
from tropha_cli.vision.frames import Frame


@dataclass(frozen=True)
class BagTopics:
    """Which of a bag's topics to read (None: the one there is)."""

    image: str | None = None
    camera_info: str | None = None
    odom: str | None = None


def perceive_bag(
    path: Path,
    *,
    bank_path: Path | None,
    camera_file: Path | None,
    refs: Mapping[str, Path],
    topics: BagTopics = BagTopics(),
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Every image of the bag through the procedure's perception; the report (``--json``).

    on_row: called with each frame's row as it is made (a trace for people).
    """
    from tropha_cli.bank.scoring import BankMatcher
    from tropha_cli.bank.store import load_bank
    from tropha_cli.dock.procedure.receivers import Transmitter, receiver_types
    from tropha_cli.dock.run.files import load_reference
    from tropha_cli.geometry.docking import CameraMount
    from tropha_cli.logs import foreign
    from tropha_cli.logs.bags import open_bag
    from tropha_cli.vision.camera_file import load_camera_file

    if bank_path is None:
        raise InputError(
            f"{path} is not a tropha docking log: replaying a foreign bag needs --bank",
            hint="give --bank BANK (and --camera-file if the bag has no CameraInfo) to run the "
            "procedure's perception on its images",
        )
    bank = load_bank(bank_path)
    references = {name: load_reference(p) for name, p in refs.items()}
    config = ProcedureConfig()
    started = time.perf_counter()
    with open_bag(path) as reader:
        streams = foreign.choose_topics(reader, topics.image, topics.camera_info, topics.odom)
        camera = (
            load_camera_file(camera_file) if camera_file else foreign.camera_of(reader, streams)
        )
        if camera is None:
            raise DataError(
                f"{path} has no CameraInfo topic and no --camera-file was given",
                hint="give the camera file the images were taken with (--camera-file camera.yaml)",
            )
        verifying = Perception.of(BankMatcher(bank), config)
        # A logged image is not a live frame: the marker search may take as long as for a file.
        perception = Perception(verifying.matcher, IMAGE_FILE_TIMEOUT_MS, config.view_cues)
        # Receiver places need the bank's docking keys; without them, only the estimates print.
        try:
            kinds = receiver_types(bank, references, str(bank_path)) if references else None
        except DataError:
            kinds = None
        transmitter = Transmitter(camera, CameraMount(), 0.0, 0.0)
        first: list[foreign.BagImage] = []
        odometry: dict[int, Pose2D | None] = {}

        def frames() -> Iterator[Frame]:
            for item in foreign.images(reader, streams):
                first[:] = first or [item]
                odometry[item.log_time_ns] = item.odometry
                yield Frame(item.image, item.log_time_ns)

        rows, evidence = [], []
        for sight in perceive(frames(), perception, kinds, transmitter):
            t_ns = sight.frame.t_ns
            t_s = (t_ns - first[0].log_time_ns) / 1e9
            lik, offsets, row = _row(sight, t_s, odometry.pop(t_ns, None), perception, config)
            rows.append(row)
            evidence.append((lik, offsets))
            if on_row is not None:
                on_row(row)
    fused = fuse_frames(rows, evidence, bank, config)
    return {
        "log": str(path),
        "foreign": True,
        "image_topic": streams.image_topic,
        "camera_info_topic": streams.camera_info_topic,
        "odom_topic": streams.odom_topic,
        "images": len(rows),
        "recognised": sum(1 for r in rows if r["recognised"]),
        "min_inliers": config.min_inliers,
        "clock": foreign.clock_note(first[0]) if first else "no images",
        "estimates": rows,
        "fused": fused,
        "replay_s": time.perf_counter() - started,
        "agrees": None,  # nothing to compare: a foreign bag holds no decisions
    }


def _row(
    sight: Any, t_s: float, odometry: Pose2D | None, perception: Perception, config: ProcedureConfig
) -> tuple[Any, Any, dict[str, Any]]:
    """One frame's likelihood and viewpoint offsets, and its row of the report: the best state
    and the continuous viewpoint, as ``tropha bank eval`` reports a single view."""
    from tropha_cli.bank.scoring import best_state, likelihood_from_similarity
    from tropha_cli.estimate.grid_filter import degree_of_belief
    from tropha_cli.estimate.viewpoint import image_view_deg

    matcher, scores = perception.matcher, sight.scores
    bank = matcher.bank
    lik = likelihood_from_similarity(scores.similarity)
    offsets = matcher.view_offsets(scores, lik, cues=perception.view_cues)
    r, v = best_state(scores.similarity)
    inliers = int(scores.inliers[r, v])
    row: dict[str, Any] = {
        "t_s": t_s,
        "robot": bank.robots[r].name,
        "view_deg": bank.angles_deg[v],  # the nearest bank view
        "view_est_deg": image_view_deg(offsets, bank.angles_deg, r, v),  # continuous
        "degree_of_belief": _finite(degree_of_belief(lik)),
        "inliers": inliers,
        "features": scores.n_features,
        # what the procedure needs to place a receiver
        "recognised": inliers >= config.min_inliers,
    }
    if odometry is not None:
        row["odometry"] = [odometry.x_m, odometry.y_m, odometry.theta_rad]
    if sight.sighting is not None:
        row["centre_xy_m"] = sight.sighting.centre_xy_m
        row["marker_found"] = sight.marker.found
    return (lik if row["recognised"] else None), offsets, row


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None  # JSON has no infinity


def fuse_frames(
    rows: list[dict[str, Any]], evidence: list[tuple[Any, Any]], bank: Any, config: ProcedureConfig
) -> dict[str, Any] | None:
    """The frames fused by the grid filter as the procedure fuses its views (None without
    odometry: nothing says how far apart the frames were taken).

    Between two frames the viewpoint moves by the change of the robot's heading: a robot that
    keeps the receiver in view while it goes round it turns as far as it goes round (the
    procedure's orbit). A frame counts as a view only when its best state has ``min_inliers``;
    one in which no receiver was recognised is a move without an image, as in the procedure.
    Acceptance is the procedure's: degree of belief, views, side odds, a settled viewpoint. Each
    fused row gets its ``fused`` estimate.
    """
    from tropha_cli.estimate.grid_filter import motion_kernel
    from tropha_cli.estimate.tracking import track

    if len(rows) < 1 or any("odometry" not in r for r in rows):
        return None
    spacing = bank.view_spacing_deg
    steps, previous = [], rows[0]["odometry"][2]
    for r in rows:
        turned = math.degrees(math.remainder(r["odometry"][2] - previous, 2 * math.pi))
        steps.append(round(turned / spacing))
        previous = r["odometry"][2]
    trace = track(
        [lik for lik, _ in evidence], steps, threshold=config.threshold,
        min_views=config.min_views, min_side_odds=config.min_side_odds,
        kernel=motion_kernel(config.motion_error_deg, spacing), stop_when_accepted=False,
        offsets=[offsets if lik is not None else None for lik, offsets in evidence],
        angles_deg=bank.angles_deg, settle_views=True,
    )  # fmt: skip
    used = [i for i, (lik, _) in enumerate(evidence) if lik is not None]
    accepted = None
    for step, i in zip(trace, used, strict=True):
        rows[i]["fused"] = {
            "robot": bank.robots[step.robot].name,
            "view_est_deg": step.view_deg,
            "degree_of_belief": _finite(step.degree_of_belief),
            "accepted": step.accepted,
        }
        if accepted is None and step.accepted:
            accepted = (step, i)
    last = trace[-1] if trace else None
    final, at = accepted or (last, None)
    if final is None:
        return {"accepted": False, "frames": 0, "robot": None}
    robot = bank.robots[final.robot]
    return {
        "accepted": accepted is not None,
        "robot": robot.name,
        "view_est_deg": final.view_deg,
        "degree_of_belief": _finite(final.degree_of_belief),
        "accepted_at_s": rows[at]["t_s"] if at is not None else None,
        "coil_view_deg": robot.coil_view_deg,  # where its coil side is seen from (bank)
        "frames": len(used),
        "motion": "the change of heading between frames, in bank views",
    }
