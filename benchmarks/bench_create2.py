"""Create 2 base figures (issue 8, section 7) against the built-in Open Interface simulator.

Run ``python benchmarks/bench_create2.py [--quick]``; prints a table and writes
bench-out/create2.json.

1. Stream parser throughput on 75-byte frames (the size of libcreate's 30-packet frame), one
   core, 5 % of the frames with a flipped bit and some line noise between frames; target
   >= 20 000 frames/s, every corrupt frame counted, none accepted. Baseline in the same run: the
   bare checksum of every frame (``sum(frame) & 0xFF`` over slices), the least any checked
   parser must do; the parser's cost is reported as a ratio to it.
2. Wheels stopped after a bump or a cliff, in simulator time from the first stream frame that
   carried it to the Drive Direct 0 0 the simulator heard: driver against the simulator on a
   pty, a 0.5 m drive interrupted at a random moment; target <= 20 ms.
3. The dead-man: the host jogs, then stops sending; simulator time from its last command to the
   stop; target <= 250 ms (the dead-man is 0.2 s).
"""

from __future__ import annotations

import random
import statistics
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _common import write_results  # noqa: E402

from tropha_cli.errors import BaseError  # noqa: E402
from tropha_cli.hw.create2 import BaseConfig, Create2Base  # noqa: E402
from tropha_cli.hw.serial_port import open_serial  # noqa: E402
from tropha_cli.protocols import create2_oi as oi  # noqa: E402
from tropha_cli.sim.pty import PtyServer  # noqa: E402
from tropha_cli.sim.world.create2 import Create2Sim  # noqa: E402

TARGET_FRAMES_PER_S = 20_000  # issue 8, section 7
TARGET_SAFETY_STOP_MS = 20.0  # issue 8, section 7
TARGET_DEADMAN_STOP_MS = 250.0  # issue 8, section 7
# The docking packets plus distance, angle, velocity, radius, wall and cliff signals: 75 bytes.
PACKETS_75 = (*oi.DOCKING_PACKETS, 19, 20, 39, 40, 27, 28, 29, 30, 8)
CONFIG = BaseConfig(port="bench", speed_mm_s=300, accel_mm_s2=1500, approach_mm=10)


def parser_throughput(frames: int) -> dict[str, float]:
    """Frames/s of the stream parser on a long recorded stream with damage and noise."""
    assert oi.frame_length(PACKETS_75) == 75
    rng = random.Random(0)
    stream = bytearray()
    clean = 0
    for _ in range(frames):
        values = {i: rng.randrange(0, 1 << (8 * oi.PACKETS[i][0])) for i in PACKETS_75}
        frame = bytearray(oi.encode_frame(PACKETS_75, values))
        if rng.random() < 0.05:
            frame[rng.randrange(1, len(frame))] ^= 1 << rng.randrange(8)
        else:
            clean += 1
        stream += frame
        if rng.random() < 0.01:
            stream += bytes([19, 72, 7, 0])  # noise that looks like a header
    data = bytes(stream)
    chunks = [data[i : i + 4096] for i in range(0, len(data), 4096)]
    parser = oi.StreamParser(PACKETS_75)
    t0 = time.perf_counter()
    accepted = sum(len(parser.feed(c)) for c in chunks)
    parse_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    checked = sum(1 for i in range(0, frames * 75, 75) if not sum(data[i : i + 75]) & 0xFF)
    baseline_s = time.perf_counter() - t0
    assert accepted == clean, f"accepted {accepted} of {clean} clean frames"
    assert checked <= frames
    return {
        "frames": frames,
        "frames_per_s": frames / parse_s,
        "accepted": accepted,
        "corrupt_counted": parser.corrupt,
        "corrupt_injected": frames - clean,
        "ratio_to_bare_checksum": parse_s / baseline_s,
    }


def _inject(server: PtyServer, sim: Create2Sim, fault: str) -> None:
    with server.lock:
        sim.inject_bump() if fault == "bump" else sim.inject_cliff(10)


def safety_stops(trials: int, fault: str) -> dict[str, float]:
    """Simulator ms from the frame carrying a bump / cliff to the wheels' stop."""
    rng = random.Random(1)
    stops = []
    for _ in range(trials):
        sim = Create2Sim(seed=rng.randrange(1000))
        with PtyServer(sim, name="create2") as server, open_serial(server.path, 115200) as port:
            with Create2Base(port, replace(CONFIG, mode="full"), server.path) as base:
                timer = threading.Timer(rng.uniform(0.2, 0.5), _inject, (server, sim, fault))
                timer.start()
                try:
                    base.drive(0.5)
                except BaseError:
                    pass
                timer.join()
            time.sleep(0.03)
            with server.lock:
                assert sim.fault_streamed_s is not None
                stop = sim.first_stop_after(sim.fault_streamed_s)
                assert stop is not None
                stops.append((stop - sim.fault_streamed_s) * 1000)
    return {"trials": trials, "median_ms": statistics.median(stops), "max_ms": max(stops)}


def deadman_stops(trials: int) -> dict[str, float]:
    """Simulator ms from the host's last jog command to the dead-man's stop."""
    stops = []
    for _ in range(trials):
        sim = Create2Sim()
        with PtyServer(sim, name="create2") as server, open_serial(server.path, 115200) as port:
            with Create2Base(port, CONFIG, server.path) as base:
                for _ in range(4):
                    base.set_wheels(100, 100)
                    time.sleep(0.05)
                time.sleep(0.4)
            with server.lock:
                last = sim.last_motion_command()
                assert last is not None
                stop = sim.first_stop_after(last.t_s)
                assert stop is not None
                stops.append((stop - last.t_s) * 1000)
    return {"trials": trials, "median_ms": statistics.median(stops), "max_ms": max(stops)}


def main() -> int:
    quick = "--quick" in sys.argv
    results = {
        "parser": parser_throughput(20_000 if quick else 100_000),
        "bump_stop": safety_stops(3 if quick else 20, "bump"),
        "cliff_stop": safety_stops(3 if quick else 20, "cliff"),
        "deadman_stop": deadman_stops(3 if quick else 10),
    }
    p = results["parser"]
    ok = {
        "parser": p["frames_per_s"] >= TARGET_FRAMES_PER_S
        and p["accepted"] + p["corrupt_injected"] == p["frames"],
        "bump_stop": results["bump_stop"]["max_ms"] <= TARGET_SAFETY_STOP_MS,
        "cliff_stop": results["cliff_stop"]["max_ms"] <= TARGET_SAFETY_STOP_MS,
        "deadman_stop": results["deadman_stop"]["max_ms"] <= TARGET_DEADMAN_STOP_MS,
    }
    print(f"{'figure':<16} {'measured':>30} {'target':>14}  ok")
    print(
        f"{'parser':<16} {p['frames_per_s']:>20,.0f} frames/s {'>= 20,000/s':>14}  {ok['parser']}"
        f"   ({p['corrupt_counted']} corrupt counted, {p['corrupt_injected']} injected, "
        f"{p['ratio_to_bare_checksum']:.1f}x the bare checksum)"
    )
    for key, target in (("bump_stop", 20), ("cliff_stop", 20), ("deadman_stop", 250)):
        r = results[key]
        print(
            f"{key:<16} {r['median_ms']:>12.1f} med {r['max_ms']:>8.1f} max ms {f'<= {target} ms':>11}  {ok[key]}"
        )
    results["ok"] = ok
    print(f"wrote {write_results('create2', results)}")
    return 0 if all(ok.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
