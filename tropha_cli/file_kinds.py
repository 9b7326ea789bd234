"""What a file is, from its first bytes: for errors when a file of one kind is given for another.

A user who passes a camera file as a bank, a bank as a camera file or an image as a dock
reference should read what the file is, not a decoder's complaint about byte 0xff.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

# The first bytes of the files a user may give in place of another, and what they are.
_MAGIC = (
    (b"\x89PNG", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"II*\x00", "a TIFF image"),
    (b"MM\x00*", "a TIFF image"),
    (b"\x89MCAP", "an MCAP log"),
    (b"%YAML", "a YAML file (a camera file?)"),
)


def file_kind(path: Path) -> str | None:
    """What a file is, from its first bytes (None: unknown, empty or unreadable)."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(512)
    except OSError:
        return None
    for magic, kind in _MAGIC:
        if head.startswith(magic):
            return kind
    if head.startswith(b"PK") and zipfile.is_zipfile(path):
        return "a zip archive (a tropha bank?)"
    if head and all(32 <= b < 127 or b in b"\t\r\n" for b in head):
        return "a text file"
    return None
