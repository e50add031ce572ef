"""The framing of an ``.rrd`` file, enough to cut a file that was cut off mid-write back to whole messages.

A recording is a 12-byte header (``RRF2``, version, options) and then messages, each a 16-byte
header (kind and payload length, little-endian u64) and its payload; a finished file ends with an
end message and a footer. A run killed or out of disk space mid-write leaves a last message with
part of its payload, and Rerun's reader then refuses the whole file; cut at the last whole
message, it reads back every frame that was written. (Layout as written by rerun-sdk 0.41; a
file that does not start with ``RRF2`` is left alone.)
"""

from __future__ import annotations

import os
import struct
import tempfile
from pathlib import Path

MAGIC = b"RRF2"
_FILE_HEADER = 12
_MESSAGE_HEADER = 16
_END = 0  #: the kind of the message that ends a finished file (its footer follows)


def whole_length(path: Path) -> int | None:
    """Bytes of the file that hold whole messages, or None when it is not an RRF2 file or is whole already."""
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        if fh.read(4) != MAGIC:
            return None
        offset = _FILE_HEADER
        while offset + _MESSAGE_HEADER <= size:
            fh.seek(offset)
            kind, length = struct.unpack("<QQ", fh.read(_MESSAGE_HEADER))
            if offset + _MESSAGE_HEADER + length > size:
                return offset  # the last message was cut off (the end message too, on a full disk)
            if kind == _END:
                return None  # a finished file: its footer follows
            offset += _MESSAGE_HEADER + length
    return offset if offset < size else None


def cut_to_whole_messages(path: Path) -> bool:
    """Truncate a cut-off recording to its whole messages (needs no free space); returns whether it was cut."""
    keep = whole_length(path)
    if keep is None:
        return False
    os.truncate(path, keep)
    return True


_COPIES: tempfile.TemporaryDirectory | None = None  #: where cut-off recordings are copied, as whole messages


def readable(path: Path) -> Path:
    """``path`` itself, or, for a recording cut off mid-write, a copy of its whole messages (which Rerun's
    reader and viewer open) in a folder removed when the process ends."""
    global _COPIES
    path = Path(path)
    try:
        keep = whole_length(path)
    except OSError:
        keep = None
    if keep is None:
        return path
    if _COPIES is None:
        _COPIES = tempfile.TemporaryDirectory(prefix="sort3d-viz-")
    copy = Path(_COPIES.name) / f"{len(os.listdir(_COPIES.name))}-{path.name}"
    with open(path, "rb") as src, open(copy, "wb") as dst:
        left = keep
        while left:
            block = src.read(min(left, 1 << 20))
            if not block:
                break
            dst.write(block)
            left -= len(block)
    return copy
