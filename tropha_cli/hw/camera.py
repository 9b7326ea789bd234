"""A camera through ``cv2.VideoCapture``: a device index, a video file or a stream URL.

Two ways to take pictures, one source: :meth:`Cv2Camera.read` gives the newest frame, as the
docking procedure wants it (a grabber thread keeps reading and keeps only the latest, so frames
that waited in the driver's buffer while the robot moved are never returned; a video file is
played at its own frame rate, like a live camera), and :meth:`Cv2Camera.frames` gives every
frame in order (calibration from a video wants them all). Implements
``tropha_cli.vision.frames.CameraSource``. Errors name the source and what to do.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from tropha_cli.errors import CameraError, DataError
from tropha_cli.vision.frames import Frame

READ_TIMEOUT_S = 1.0  # a live camera delivers 15-60 frames/s: a second without one is a failure
FILE_FPS_DEFAULT = 30.0  # when a video file does not say its frame rate
FAILED_READS_DISCONNECT = 5  # consecutive failed grabs that mean the camera is gone


class Capture(Protocol):
    """What the source needs of a ``cv2.VideoCapture``."""

    def isOpened(self) -> bool: ...  # noqa: N802 - OpenCV's name
    def read(self) -> tuple[bool, Any]: ...
    def get(self, prop: int) -> float: ...
    def release(self) -> None: ...


def parse_source(text: str | int | Path) -> int | str:
    """``"0"`` -> device 0; anything else (and any ``Path``) a video file or a stream URL."""
    if isinstance(text, int | Path):
        return text if isinstance(text, int) else str(text)
    value = str(text).strip()
    return int(value) if value.isdigit() else value


def describe(source: int | str) -> str:
    """``camera 0``, ``video board.mp4`` or ``stream rtsp://...`` for messages."""
    if isinstance(source, int):
        return f"camera {source}"
    return f"stream {source}" if "://" in source else f"video {source}"


class Cv2Camera:
    """One camera, video file or stream; a context manager that releases the capture on exit.

    ``capture`` replaces the ``cv2.VideoCapture`` (tests). ``timeout_s`` bounds :meth:`read`.
    """

    def __init__(
        self,
        source: int | str | Path,
        timeout_s: float = READ_TIMEOUT_S,
        capture: Capture | None = None,
    ) -> None:
        self.source = parse_source(source)
        self.where = describe(self.source)
        self.timeout_s = timeout_s
        self.is_file = isinstance(self.source, str) and "://" not in self.source
        self._capture = capture
        self._opened = capture is not None
        self._lock = threading.Condition()
        self._latest: Frame | None = None
        self._seq = 0
        self._returned = 0
        self._failure: str | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.grabbed = 0  # frames the grabber read (most are dropped when nobody asks)

    def __enter__(self) -> Cv2Camera:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        """Open the capture; raises ``DataError`` for a missing file, ``CameraError`` otherwise."""
        if self._capture is None:
            if self.is_file and not Path(str(self.source)).is_file():
                raise DataError(f"{self.where} does not exist", hint="check the file name")
            import cv2

            self._capture = cv2.VideoCapture(self.source)
        if not self._capture.isOpened():
            self._capture.release()
            if self.is_file:
                raise DataError(
                    f"{self.where} cannot be opened",
                    hint="give a video file OpenCV can decode (MP4, AVI, MKV)",
                )
            raise CameraError(
                f"{self.where} cannot be opened",
                hint="check the index (0 is the first camera) and that no other program uses it"
                if isinstance(self.source, int)
                else "check the URL and that the stream is running",
            )
        self._opened = True

    def close(self) -> None:
        """Stop the grabber and release the capture."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._capture is not None and self._opened:
            self._capture.release()
            self._opened = False

    def read(self) -> Frame:
        """The newest frame, never one returned before; ``CameraError`` when none comes in time."""
        if self._thread is None:
            self._start_grabber()
        deadline = time.monotonic() + self.timeout_s
        with self._lock:
            while self._seq == self._returned and self._failure is None:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise CameraError(
                        f"no frame from {self.where} in {self.timeout_s:g} s",
                        hint="check the cable and the camera's power; another program may hold it",
                    )
                self._lock.wait(left)
            if self._seq == self._returned:
                raise CameraError(
                    f"{self.where} {self._failure}",
                    hint="check the cable and the camera" if not self.is_file else None,
                )
            assert self._latest is not None
            self._returned = self._seq
            return self._latest

    def frames(self, limit: int | None = None) -> Iterator[Frame]:
        """Every frame in order (no dropping), up to ``limit``; a file ends, a camera raises."""
        capture = self._open_capture()
        count = 0
        while limit is None or count < limit:
            ok, image = capture.read()
            if not ok:
                if self.is_file:
                    return
                raise CameraError(
                    f"{self.where} stopped delivering frames", hint="check the cable and the camera"
                )
            count += 1
            yield Frame(image, time.time_ns())

    # -- internals -------------------------------------------------------------------------------

    def _open_capture(self) -> Capture:
        if not self._opened:
            self.open()
        assert self._capture is not None
        return self._capture

    def _start_grabber(self) -> None:
        capture = self._open_capture()
        period = 0.0
        if self.is_file:
            fps = capture.get(5)  # cv2.CAP_PROP_FPS
            period = 1.0 / (fps if fps and fps > 0 else FILE_FPS_DEFAULT)
        self._thread = threading.Thread(
            target=self._grab, args=(capture, period), name=f"camera-{self.where}", daemon=True
        )
        self._thread.start()

    def _grab(self, capture: Capture, period: float) -> None:
        """Read frames as they come; keep only the newest (the others were stale anyway)."""
        failures = 0
        next_t = time.monotonic()
        while not self._stop.is_set():
            try:
                ok, image = capture.read()
            except Exception as err:  # OpenCV backends raise cv2.error on a lost device
                ok, image, failure = False, None, f"disconnected ({err})"
            else:
                failure = "ended" if self.is_file else "disconnected (no more frames)"
            if not ok or image is None:
                failures += 1
                if self.is_file or failures >= FAILED_READS_DISCONNECT:
                    with self._lock:
                        self._failure = failure
                        self._lock.notify_all()
                    return
                continue
            failures = 0
            t_ns = time.time_ns()
            with self._lock:
                self._latest = Frame(np.asarray(image), t_ns)
                self._seq += 1
                self.grabbed += 1
                self._lock.notify_all()
            if period:
                # A file has no camera clock: play it at its frame rate, like a live camera.
                next_t += period
                self._stop.wait(max(0.0, next_t - time.monotonic()))
