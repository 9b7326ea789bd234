"""The cv2 camera source: on video files written by cv2.VideoWriter, and on captures that fail."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from tropha_cli.errors import CameraError, DataError
from tropha_cli.hw.camera import Cv2Camera, describe, parse_source
from tropha_cli.vision.frames import CameraSource, Frame

SIZE = (64, 48)


def write_video(path: Path, count: int, fps: float) -> Path:
    """Frame k is uniformly grey at level 10 + 4 k (MJPG keeps a flat grey within 2 levels)."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, SIZE)
    assert writer.isOpened()
    for k in range(count):
        writer.write(np.full((SIZE[1], SIZE[0], 3), 10 + 4 * k, np.uint8))
    writer.release()
    return path


def index_of(frame: Frame) -> int:
    return round((float(frame.image.mean()) - 10) / 4)


def test_frames_gives_every_frame_of_a_file_in_order(tmp_path: Path) -> None:
    video = write_video(tmp_path / "v.avi", 40, 30.0)
    with Cv2Camera(video) as camera:
        indices = [index_of(f) for f in camera.frames()]
    assert indices == list(range(40))


def test_read_gives_the_newest_frame_and_drops_stale_ones(tmp_path: Path) -> None:
    video = write_video(tmp_path / "v.avi", 60, 50.0)
    with Cv2Camera(video) as camera:
        source: CameraSource = camera  # the protocol the docking procedure uses
        first = source.read()
        time.sleep(0.6)  # 30 frames come meanwhile; a buffered reader would return the next one
        later = source.read()
        again = source.read()
    assert index_of(first) <= 3
    assert index_of(later) >= index_of(first) + 20
    assert index_of(again) > index_of(later) and again.t_ns > later.t_ns  # never the same twice


def test_a_file_that_ends_raises(tmp_path: Path) -> None:
    video = write_video(tmp_path / "v.avi", 5, 100.0)
    with Cv2Camera(video) as camera, pytest.raises(CameraError, match="ended"):
        for _ in range(10):
            camera.read()


class StuckCapture:
    """A capture that opens but whose frames come slowly, or stop coming, or never open."""

    def __init__(self, delay_s: float = 0.0, good: int = 10**9, opens: bool = True) -> None:
        self.delay_s, self.good, self.opens = delay_s, good, opens
        self.released = False

    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's name
        return self.opens

    def read(self) -> tuple[bool, np.ndarray | None]:
        time.sleep(self.delay_s)
        if self.good <= 0:
            return False, None
        self.good -= 1
        return True, np.zeros((4, 4, 3), np.uint8)

    def get(self, prop: int) -> float:
        return 0.0

    def release(self) -> None:
        self.released = True


def test_no_frame_in_time_is_a_camera_error() -> None:
    capture = StuckCapture(delay_s=0.5)
    with Cv2Camera(0, timeout_s=0.1, capture=capture) as camera:
        t0 = time.monotonic()
        with pytest.raises(CameraError, match="no frame from camera 0 in 0.1 s") as err:
            camera.read()
        assert time.monotonic() - t0 < 0.4
    assert err.value.hint and capture.released


def test_a_disconnect_is_a_camera_error() -> None:
    capture = StuckCapture(good=2, delay_s=0.01)
    with Cv2Camera(1, capture=capture) as camera:
        camera.read()
        with pytest.raises(CameraError, match="camera 1 disconnected"):
            for _ in range(5):
                camera.read()
    with (
        Cv2Camera(1, capture=StuckCapture(good=1)) as camera,
        pytest.raises(CameraError, match="stopped"),
    ):
        list(camera.frames())


def test_sources_that_do_not_open(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="does not exist"):
        Cv2Camera(tmp_path / "missing.mp4").open()
    (tmp_path / "junk.mp4").write_bytes(b"not a video")
    with pytest.raises(DataError, match="cannot be opened"):
        Cv2Camera(tmp_path / "junk.mp4").open()
    with pytest.raises(CameraError, match="camera 7 cannot be opened") as err:
        Cv2Camera(7, capture=StuckCapture(opens=False)).open()
    assert "index" in (err.value.hint or "")


def test_source_names() -> None:
    assert parse_source("0") == 0 and parse_source(2) == 2
    assert parse_source(Path("0")) == "0"  # a file named 0 stays a file
    assert parse_source("rtsp://cam/1") == "rtsp://cam/1"
    assert describe(0) == "camera 0" and describe("rtsp://cam/1").startswith("stream")
    assert describe("a.mp4") == "video a.mp4"
