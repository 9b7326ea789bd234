"""Ctrl-C ends every command with ``Error: interrupted`` and exit code 130, not click's "Aborted."."""

from __future__ import annotations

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
