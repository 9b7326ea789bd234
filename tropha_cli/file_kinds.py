"""What a file is, from its first bytes: for errors when a file of one kind is given for another.

A user who passes a camera file as a bank, a bank as a camera file or an image as a dock
reference should read what the file is, not a decoder's complaint about byte 0xff.
"""

from __future__ import annotations

from pathlib import Path

HEAD_BYTES = 512  # how much of a file its kind is told from
TEXT = "a text file"
ZIP = "a zip archive (a tropha bank?)"

# The first bytes of the files a user may give in place of another, and what they are.
_MAGIC = (
    (b"\x89PNG", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"II*\x00", "a TIFF image"),
    (b"MM\x00*", "a TIFF image"),
    (b"\x89MCAP", "an MCAP log"),
    (b"%YAML", "a YAML file (a camera file?)"),
    (b"PK\x03\x04", ZIP),
)


def kind_of(head: bytes) -> str | None:
    """What a file starting with ``head`` is: one of the kinds above, ``TEXT`` (printable
    ASCII), or None (unknown, or empty)."""
    for magic, kind in _MAGIC:
        if head.startswith(magic):
            return kind
    if head and all(32 <= b < 127 or b in b"\t\r\n" for b in head[:HEAD_BYTES]):
        return TEXT
    return None


def file_kind(path: Path) -> str | None:
    """:func:`kind_of` the file at ``path`` (None also when it cannot be read)."""
    try:
        with open(path, "rb") as handle:
            return kind_of(handle.read(HEAD_BYTES))
    except OSError:
        return None


def other_kind(head: bytes) -> str | None:
    """The kind of a file that is recognisably not text (an image, a log, an archive, YAML)."""
    kind = kind_of(head)
    return None if kind == TEXT else kind
