"""Ctrl-C ends every command with ``Error: interrupted`` and exit code 130, not click's "Aborted."."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from dock_images import write_blank

from tropha_cli.cli import main

# A real `tropha calibrate` run through the entry point, whose board search blocks (as a slow
# search on a large image would) after telling the test it has started.
BLOCKING_RUN = """
import signal, sys, time
import tropha_cli.vision.boards as boards

# A test run started in the background inherits SIGINT ignored, and then Python installs no
# handler; a terminal's Ctrl-C reaches a foreground process, which has Python's default one.
signal.signal(signal.SIGINT, signal.default_int_handler)

def blocking_search(*args, **kwargs):
    print("searching", flush=True)
    time.sleep(60)

boards.search_board = blocking_search
from tropha_cli.cli import main
main(sys.argv[1:])
"""


def test_sigint_during_a_command(tmp_path: Path) -> None:
    image = tmp_path / "view.png"
    write_blank(image)
    args = ["calibrate", str(image), "--cols", "9", "--rows", "6", "--square-mm", "25"]
    with subprocess.Popen(
        [sys.executable, "-c", BLOCKING_RUN, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    ) as process:
        assert process.stdout is not None
        assert process.stdout.readline().strip() == "searching"
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=30)
    assert process.returncode == 130
    assert err.strip() == "Error: interrupted"


@pytest.mark.parametrize("where", ["command", "group"])
def test_keyboard_interrupt_in_a_command(
    where: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    if where == "command":
        monkeypatch.setattr("tropha_cli.vision.camera_file.load_camera_file", interrupted)
    else:  # before any command runs: while the group sets up logging
        monkeypatch.setattr("logging.basicConfig", interrupted)
    with pytest.raises(SystemExit) as exit_info:
        main(
            ["marker", "pose", "x.png", "--camera-file", "c.yaml", "--marker", "chessboard:7x6:20"]
        )
    assert exit_info.value.code == 130
    err = capsys.readouterr().err
    assert "Error: interrupted" in err and "Aborted" not in err and "Traceback" not in err


def _children(pid: int) -> set[int]:
    """The processes ``pid`` started, and theirs (Linux /proc)."""
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids = (task / "children").read_text().split()
        except OSError:
            continue
        for kid in map(int, kids):
            found |= {kid} | _children(kid)
    return found


def _running(pids: set[int]) -> list[int]:
    """Those of ``pids`` still running after a moment. A zombie is not: it runs nothing and holds
    nothing but its entry, and multiprocessing's resource tracker, which ends on seeing its parent
    gone, is left as one for init to reap (which a container's init may never do)."""
    import time

    time.sleep(0.5)
    running = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            running.append(pid)
    return running


@pytest.mark.parametrize("jobs", [1, 2])
def test_ctrl_c_stops_a_run_of_trials_at_once(jobs: int, sim_world: Path, tmp_path: Path) -> None:
    """A real SIGINT to `tropha dock --sim --trials 400`: exit 130 within the issue's 1 s, the
    finished trials summarised, no process left, and every log readable (the interrupted ones
    marked incomplete)."""
    import time

    from tropha_cli.dock.run.dock_log import read_dock_log

    logs = tmp_path / "logs"
    args = ["dock", "--sim", str(sim_world), "--trials", "400", "--jobs", str(jobs)]
    with subprocess.Popen(
        [sys.executable, "-m", "tropha_cli", *args, "--log-dir", str(logs)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # As a terminal's foreground process has it (a test's background run inherits SIGINT
        # ignored, and Python then installs no handler).
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    ) as process:
        deadline = time.monotonic() + 120
        while len(list(logs.glob("*.mcap"))) < jobs + 2 and time.monotonic() < deadline:
            time.sleep(0.05)  # until some trials have finished
        children = _children(process.pid)
        assert len(children) >= (jobs if jobs > 1 else 0)
        sent = time.monotonic()
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=30)
        took_s = time.monotonic() - sent
    # 130, not killed by the SIGINT itself (-2): that happened to about half the runs with one
    # process while every log compiled rosbags' serialisers anew (logs/cdr.py says why)
    assert process.returncode == 130, err
    assert took_s <= 1.0, f"Ctrl-C took {took_s:.2f} s to end the run"
    finished = int(re.search(r"interrupted: (\d+) of 400 trials finished", err).group(1))  # type: ignore[union-attr]
    assert finished >= 1 and f"docked       {finished} of {finished}" in out
    assert _running(children) == []
    ends = [read_dock_log(path).end for path in sorted(logs.glob("*.mcap"))]
    complete = [e for e in ends if e is not None and e["complete"] == "true"]
    assert len(complete) == finished
    assert [
        e for e in ends if e not in complete and e != {"complete": "false", "result": "interrupted"}
    ] == []
    assert "Traceback" not in err
