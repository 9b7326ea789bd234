"""A bag tropha did not write, seen through the procedure's perception (``tropha dock --replay``).

It holds images, maybe odometry, and no decisions: nothing is replayed. Each image goes through
the runner's perception-only mode (``runner.perceive``), as the procedure would score it; the
report lists, per frame, the best (type, viewpoint) and whether a receiver was recognised.
"""

from __future__ import annotations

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

        rows = []
        for sight in perceive(frames(), perception, kinds, transmitter):
            t_ns = sight.frame.t_ns
            t_s = (t_ns - first[0].log_time_ns) / 1e9
            row = _row(sight, t_s, odometry.pop(t_ns, None), bank, config)
            rows.append(row)
            if on_row is not None:
                on_row(row)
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
        "replay_s": time.perf_counter() - started,
        "agrees": None,  # nothing to compare: a foreign bag holds no decisions
    }


def _row(
    sight: Any, t_s: float, odometry: Pose2D | None, bank: Any, config: ProcedureConfig
) -> dict[str, Any]:
    """One frame's row of the report: the best (type, viewpoint), and what else was seen."""
    inliers = sight.scores.inliers
    r, v = divmod(int(inliers.argmax()), inliers.shape[1])
    row: dict[str, Any] = {
        "t_s": t_s,
        "robot": bank.robots[r].name,
        "view_deg": bank.angles_deg[v],
        "inliers": int(inliers[r, v]),
        "features": sight.scores.n_features,
        # what the procedure needs to place a receiver
        "recognised": int(inliers[r, v]) >= config.min_inliers,
    }
    if odometry is not None:
        row["odometry"] = [odometry.x_m, odometry.y_m, odometry.theta_rad]
    if sight.sighting is not None:
        row["centre_xy_m"] = sight.sighting.centre_xy_m
        row["marker_found"] = sight.marker.found
    return row
