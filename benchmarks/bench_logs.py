"""Log speed and size: writing 640x480 grey PNG images, a minute of a run, reading it back.

Run ``python benchmarks/bench_logs.py [--quick]``; prints a table and writes bench-out/logs.json.

Frames are rendered in the docking scene of ``tropha_cli.sim.world.dock_scene`` (lens distortion,
blur, sensor noise: noise is what makes real PNGs large), converted to grey.
1. Writer throughput: images per second through ``LogWriter.write`` of a PNG
   ``CompressedImage`` (PNG encoding included), against a baseline in the same run: the PNG
   encoding alone (``cv2.imencode``); and raw ``sensor_msgs/Image`` for comparison.
2. The log's size per minute of a run: 2 images/s with their CameraInfo, odometry, tf,
   velocity commands and ground truth at 20 Hz, charger readings at 10 Hz, a DockEvent per
   second (what the docking procedure records), for zstd, lz4 and uncompressed chunks.
3. Reader throughput on that minute: every message decoded (images left as PNG bytes, as the
   reader returns them), then with the images decoded to pixels; as messages per second and as
   a multiple of the log's own time span. Baseline: reading the file's bytes. The same for a
   copy without its summary (a killed run: the reader scans it).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _common import write_results  # noqa: E402

from tropha_cli.geometry.transforms import Pose2D  # noqa: E402
from tropha_cli.logs import messages as m  # noqa: E402
from tropha_cli.logs.mcap_log import LogReader, LogWriter  # noqa: E402
from tropha_cli.sim.world.dock_scene import (  # noqa: E402
    CAMERA,
    docking_scene,
    random_start,
    render_dock_view,
)

NS = 1_000_000_000
IMAGE_TOPIC = "/camera/image/compressed"


def grey_frames(count: int) -> list[np.ndarray]:
    """Grey 640x480 frames of the docking scene from random poses near the dock."""
    scene = docking_scene()
    rng = np.random.default_rng(1)
    out = []
    for i in range(count):
        image, _truth = render_dock_view(scene, random_start(rng), seed=i)
        out.append(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
    return out


def best_of(repeats: int, fn: Any) -> float:
    """The fastest of ``repeats`` runs of ``fn()``, in seconds (the least disturbed one)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def writer_throughput(frames: list[np.ndarray], count: int, tmp: Path) -> dict[str, Any]:
    """Images per second: PNG CompressedImage through the writer, PNG alone, raw Image."""
    images = [frames[i % len(frames)] for i in range(count)]

    def png_only() -> None:
        for image in images:
            cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, m.PNG_COMPRESSION])

    def logged(kind: str) -> None:
        with LogWriter(tmp / f"w-{kind}.mcap") as log:
            for i, image in enumerate(images):
                t = i * NS // 2
                if kind == "png":
                    log.write(IMAGE_TOPIC, m.COMPRESSED_IMAGE, m.compressed_image(image, t, "c"), t)
                else:
                    log.write("/camera/image_raw", m.IMAGE, m.raw_image(image, t, "c"), t)

    # Interleaved, best of each: a shared machine's load hits both sides alike.
    png_s = log_s = raw_s = float("inf")
    for _ in range(3):
        png_s = min(png_s, best_of(1, png_only))
        log_s = min(log_s, best_of(1, lambda: logged("png")))
        raw_s = min(raw_s, best_of(1, lambda: logged("raw")))
    png_bytes = (tmp / "w-png.mcap").stat().st_size
    return {
        "images": count,
        "png_level": m.PNG_COMPRESSION,
        "png_kb_per_image": png_bytes / count / 1024,
        "log_png_images_per_s": count / log_s,
        "png_encode_only_images_per_s": count / png_s,
        "log_vs_png_encode": log_s / png_s,
        "log_raw_images_per_s": count / raw_s,
        "raw_kb_per_image": (tmp / "w-raw.mcap").stat().st_size / count / 1024,
    }


def write_minute(path: Path, frames: list[np.ndarray], seconds: int, compression: str) -> int:
    """A run of ``seconds`` as the procedure logs it; returns the message count."""
    count = 0
    with LogWriter(path, compression=compression) as log:  # type: ignore[arg-type]
        mount = np.eye(4)
        mount[:3, 3] = [0.1, 0.0, 0.2]
        log.write("/tf_static", m.TF_MESSAGE, m.tf_message([m.transform_stamped(mount, 0, "base_link", "camera_link")]), 0)  # fmt: skip
        count += 1
        for i in range(seconds * 20):  # the 20 Hz clock of the run
            t = i * NS // 20
            pose = Pose2D(0.01 * i, 0.002 * i, 0.001 * i)
            log.write("/odom", m.ODOMETRY, m.odometry(pose, t, linear_m_s=0.1), t)
            log.write("/tf", m.TF_MESSAGE, m.tf_message([m.transform_stamped(pose.to_transform(), t, "odom", "base_link")]), t)  # fmt: skip
            log.write("/cmd_vel", m.TWIST, m.twist(0.1, 0.0), t)
            log.write("/sim/truth/transmitter", m.POSE_STAMPED, m.pose_stamped(pose, t), t)
            count += 4
            if i % 2 == 0:
                log.write("/charger/state", m.BATTERY_STATE, m.battery_state(t, 0.5, 5.0), t)
                count += 1
            if i % 10 == 0:
                image = frames[(i // 10) % len(frames)]
                log.write(IMAGE_TOPIC, m.COMPRESSED_IMAGE, m.compressed_image(image, t, "camera_optical_frame"), t)  # fmt: skip
                log.write("/camera/camera_info", m.CAMERA_INFO, m.camera_info(CAMERA, t, "camera_optical_frame"), t)  # fmt: skip
                count += 2
            if i % 20 == 0:
                event = m.dock_event(t, "identify", "estimate", step=i, robot_type="R2", viewpoint_deg=135.0, degree_of_belief=1.2, detail={"scores": list(range(32))})  # fmt: skip
                log.write("/tropha/dock/event", m.DOCK_EVENT, event, t)
                count += 1
    return count


def reader_throughput(path: Path, span_s: float, repeats: int) -> dict[str, Any]:
    """Decoding every message, with and without image pixels, against reading the bytes."""
    counted: list[int] = []

    def read_all(pixels: bool) -> None:
        n = 0
        with LogReader(path) as reader:
            for item in reader.messages():
                if pixels and item.topic == IMAGE_TOPIC:
                    m.decode_compressed_image(item.message)
                n += 1
        counted.append(n)

    bytes_s = best_of(repeats, lambda: path.read_bytes())
    decode_s = best_of(repeats, lambda: read_all(False))
    pixels_s = best_of(repeats, lambda: read_all(True))
    return {
        "messages": counted[0],
        "messages_per_s": counted[0] / decode_s,
        "x_real_time": span_s / decode_s,
        "x_real_time_with_pixels": span_s / pixels_s,
        "vs_reading_bytes": decode_s / bytes_s,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer images, a shorter run")
    args = parser.parse_args()
    cv2.setNumThreads(1)  # figures per core
    seconds = 20 if args.quick else 60
    frames = grey_frames(8 if args.quick else 20)
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        writer = writer_throughput(frames, 40 if args.quick else 200, tmp)
        sizes = {}
        for compression in ("zstd", "lz4", "none"):
            path = tmp / f"run-{compression}.mcap"
            start = time.perf_counter()
            count = write_minute(path, frames, seconds, compression)
            wall = time.perf_counter() - start
            sizes[compression] = {
                "mb_per_minute": path.stat().st_size / 1e6 * 60 / seconds,
                "write_x_real_time": seconds / wall,
                "messages": count,
            }
        path = tmp / "run-zstd.mcap"
        reader = reader_throughput(path, seconds, 1 if args.quick else 3)
        cut = max(_chunk_offsets(path))
        scanned = tmp / "run-killed.mcap"
        scanned.write_bytes(path.read_bytes()[:cut])  # a killed run: no summary, last chunk gone
        scan = reader_throughput(scanned, seconds, 1 if args.quick else 3)
        with LogReader(scanned) as log:
            scan["damage"] = log.damage

    print(f"log writer, {writer['images']} grey 640x480 frames of the docking scene, one core")
    print(f"  PNG level {writer['png_level']}: {writer['png_kb_per_image']:.0f} kB per image")
    print(
        f"  logged as PNG CompressedImage: {writer['log_png_images_per_s']:.0f} images/s "
        f"(PNG encoding alone {writer['png_encode_only_images_per_s']:.0f}/s: "
        f"x{writer['log_vs_png_encode']:.2f} the time)"
    )
    print(
        f"  logged as raw Image: {writer['log_raw_images_per_s']:.0f} images/s, "
        f"{writer['raw_kb_per_image']:.0f} kB per image"
    )
    print(
        f"a run ({seconds} s simulated, 2 images/s, 20 Hz odometry/tf/cmd_vel/truth, 10 Hz charger)"
    )
    for name, row in sizes.items():
        print(
            f"  {name:5s} {row['mb_per_minute']:6.1f} MB per minute, written at "
            f"{row['write_x_real_time']:.0f}x real time ({row['messages']} messages)"
        )
    for name, row in (("indexed", reader), ("killed (scan)", scan)):
        print(
            f"reader, {name}: {row['messages_per_s']:.0f} messages/s = {row['x_real_time']:.0f}x "
            f"the log's span ({row['x_real_time_with_pixels']:.0f}x with PNG decoding), "
            f"x{row['vs_reading_bytes']:.1f} the time of reading the bytes"
        )
    result = {
        "area": "logs",
        "writer": writer,
        "run_size": sizes,
        "reader": reader,
        "reader_scan": scan,
    }
    demo = demo_log(ROOT / "logs" / "demo.mcap")
    if demo:
        result["demo_log"] = demo
        print(
            f"logs/demo.mcap: {demo['mb']:.1f} MB for {demo['span_s']:.0f} s of run "
            f"({demo['images']} frames): {demo['attachments_mb']:.1f} MB attached inputs, "
            f"messages {demo['messages_mb_per_minute']:.1f} MB per minute"
        )
    print(f"wrote {write_results('logs', result)}")
    return 0


def demo_log(path: Path) -> dict[str, Any] | None:
    """Size of the shipped demo log: attached inputs, and messages per minute of its run."""
    if not path.exists():
        return None
    with LogReader(path) as log:
        attached = sum(len(a.data) for a in log.attachments())
        span = log.time_range_ns() or (0, 1)
        images = sum(t.count for t in log.topics() if t.type == m.COMPRESSED_IMAGE)
    span_s = max((span[1] - span[0]) / NS, 1e-9)
    size = path.stat().st_size
    return {
        "mb": size / 1e6,
        "span_s": span_s,
        "images": images,
        "attachments_mb": attached / 1e6,
        "messages_mb_per_minute": (size - attached) / 1e6 * 60 / span_s,
    }


def _chunk_offsets(path: Path) -> list[int]:
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    return [c.chunk_start_offset for c in summary.chunk_indexes]


if __name__ == "__main__":
    sys.exit(main())
