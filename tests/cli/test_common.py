"""Helpers of the command modules: the output path checked before the work."""

from __future__ import annotations

from pathlib import Path

import pytest

from tropha_cli.cli.common import check_output_path
from tropha_cli.errors import DataError


def test_a_writable_path_passes_and_leaves_nothing_behind(tmp_path: Path) -> None:
    check_output_path(tmp_path / "camera.yaml")
    check_output_path(tmp_path / "new" / "folders" / "camera.yaml")  # atomic_write makes them
    assert list(tmp_path.iterdir()) == []


def test_a_folder_in_the_way(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="it is a folder") as info:
        check_output_path(tmp_path, option="--csv", what="table")
    assert "give --csv a file path" in (info.value.hint or "")


def test_a_file_where_a_folder_should_be(tmp_path: Path) -> None:
    blocker = tmp_path / "notes.txt"
    blocker.write_text("a file")
    with pytest.raises(DataError, match="notes.txt is not a folder") as info:
        check_output_path(blocker / "sub" / "x.bank", what="bank file")
    assert "cannot write bank file" in info.value.message and "-o" in (info.value.hint or "")


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs a /proc file system")
def test_a_folder_where_no_file_can_be_made() -> None:
    # The case; root passes permission checks, so only trying tells.
    with pytest.raises(DataError, match="no file can be made in /proc"):
        check_output_path(Path("/proc/x.bank"), what="bank file")
