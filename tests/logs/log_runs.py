"""A small run as the docking procedure logs it, written fresh for the log tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.logs import messages as m
from tropha_cli.logs.mcap_log import LogWriter

PERIOD_NS = 50_000_000  # 20 Hz odometry, as a run writes it


def write_run(path: Path, seconds: float, **options: object) -> int:
    """A run of ``seconds``: odometry at 20 Hz, a grey image every 0.5 s; returns the count."""
    rng = np.random.default_rng(7)
    count = 0
    with LogWriter(path, **options) as log:  # type: ignore[arg-type]
        log.write(
            "/tf_static",
            m.TF_MESSAGE,
            m.tf_message([m.transform_stamped(np.eye(4), 0, "base_link", "camera_link")]),
            0,
        )
        count += 1
        for i in range(int(seconds * 1e9 / PERIOD_NS)):
            t_ns = i * PERIOD_NS
            log.write("/odom", m.ODOMETRY, m.odometry(Pose2D(0.001 * i, 0.0, 0.0), t_ns), t_ns)
            count += 1
            if i % 10 == 0:
                image = rng.integers(0, 255, (48, 64), dtype=np.uint8)
                msg = m.compressed_image(image, t_ns, "camera_optical_frame")
                log.write("/camera/image_raw/compressed", m.COMPRESSED_IMAGE, msg, t_ns)
                count += 1
    return count
