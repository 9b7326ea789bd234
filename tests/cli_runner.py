"""Run tropha's real entry point in-process: its error handling, messages and exit codes."""

from __future__ import annotations

import pytest

from tropha_cli.cli import main


def run_main(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``tropha ARGS``, as a user's shell would see them."""
    capsys.readouterr()
    try:
        main(args)
        code = 0
    except SystemExit as done:
        code = int(done.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err
