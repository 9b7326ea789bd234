"""A run killed with kill -9 leaves a log that reads up to its last complete chunk."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from log_runs import PERIOD_NS

from tropha_cli.logs.mcap_log import LogReader

# The child logs a run (20 Hz odometry, an image every 0.5 s) and either pauses at a known log
# time without closing the log, or keeps writing until it is killed.
CHILD = f"""
import sys, time
import numpy as np
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.logs import messages as m
from tropha_cli.logs.mcap_log import LogWriter

path, stop_ns = sys.argv[1], int(sys.argv[2])
log = LogWriter(path)
image = np.random.default_rng(0).integers(0, 255, (120, 160), dtype=np.uint8)
i = 0
while stop_ns < 0 or i * {PERIOD_NS} <= stop_ns:
    t = i * {PERIOD_NS}
    log.write("/odom", m.ODOMETRY, m.odometry(Pose2D(0.001 * i, 0.0, 0.0), t), t)
    if i % 10 == 0:
        log.write("/camera/image_raw/compressed", m.COMPRESSED_IMAGE,
                  m.compressed_image(image, t, "camera_optical_frame"), t)
    i += 1
print("ready", flush=True)
time.sleep(60)
"""


def start_child(path: Path, stop_ns: int) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path), str(stop_ns)],
        stdout=subprocess.PIPE,
        text=True,
    )


def kill(proc: subprocess.Popen[str]) -> None:
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL


def test_kill_9_loses_at_most_about_one_second(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    last_ns = 5_500_000_000
    proc = start_child(path, last_ns)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
    finally:
        kill(proc)
    with LogReader(path) as reader:
        times = [x.log_time_ns for x in reader.messages(["/odom"])]
        images = list(reader.messages(["/camera/image_raw/compressed"]))
        assert reader.damage is not None and "the writer did not finish" in reader.damage
        assert not reader.indexed
    assert times == [i * PERIOD_NS for i in range(len(times))]  # nothing before the end lost
    assert last_ns - times[-1] <= 1_000_000_000  # at most about one second of the run
    assert len(images) >= 10


def test_kill_9_while_writing_leaves_a_readable_prefix(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc = start_child(path, -1)
    try:
        deadline = time.monotonic() + 60
        while (not path.exists() or path.stat().st_size < 300_000) and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        kill(proc)
    with LogReader(path) as reader:
        times = [x.log_time_ns for x in reader.messages(["/odom"])]
        assert reader.damage is not None and reader.damage.startswith("truncated at byte ")
    assert len(times) > 20
    assert times == [i * PERIOD_NS for i in range(len(times))]
