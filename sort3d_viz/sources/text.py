"""Reading a user's text file: its text, or one error naming it (unreadable, or not text at all)."""

from __future__ import annotations

import stat
from pathlib import Path

import numpy as np

from tracker.tracker import MAX_COORDINATE  # noqa: F401  (the readers' limit too)

from ..errors import SequenceError


#: a documented limit: the largest text file read (MOT20's biggest det.txt is about 30 MB)
MAX_TEXT_BYTES = 1 << 30
#: a documented limit: the most frames a sequence may have (boxes hold at most the tracker's MAX_COORDINATE)
MAX_FRAMES = 10**7
#: a documented limit: the largest image side a sequence or camera may declare
MAX_SIDE = 32768


def check_readable_file(path: Path) -> None:
    """Refuse, in one line, what is not a regular file (a FIFO would block for ever) or is past ``MAX_TEXT_BYTES``."""
    try:
        st = Path(path).stat()
    except OSError as exc:
        raise SequenceError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if not stat.S_ISREG(st.st_mode):
        raise SequenceError(f"{path}: not a regular file (a pipe or a device cannot be read as a table)")
    if st.st_size > MAX_TEXT_BYTES:
        raise SequenceError(f"{path}: {st.st_size / 2**30:.1f} GiB; text files of at most {MAX_TEXT_BYTES / 2**30:.0f} GiB are read")


def read_text(path: Path) -> str:
    """The file's UTF-8 text; raises SequenceError naming the file when it cannot be read or is not text."""
    check_readable_file(path)
    try:
        return Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise SequenceError(f"{path}: not a text file (byte {exc.start} is not UTF-8)") from None
    except OSError as exc:
        raise SequenceError(f"{path}: cannot read ({exc.strerror or exc})") from None


def check_table(path: Path, rows: np.ndarray, value_columns: slice, first_frame: int = 1) -> None:
    """Refuse, naming the row, a frame (column 0) that is not a whole number or lies past ``MAX_FRAMES``, and
    box values (``value_columns``) beyond ``MAX_COORDINATE``: either would be tracked as something else
    silently (frame 3.5 as frame 3) or overflow into a box of no size."""
    if not len(rows):
        return
    frames = rows[:, 0]
    bad = (frames != np.round(frames)) | (frames > MAX_FRAMES + first_frame)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise SequenceError(f"{path}: row {k + 1}'s frame {frames[k]:g} is not a frame number (whole, at most {MAX_FRAMES:,})")
    far = (np.abs(rows[:, value_columns]) > MAX_COORDINATE).any(axis=1)
    if far.any():
        raise SequenceError(f"{path}: row {int(np.flatnonzero(far)[0]) + 1} holds a value beyond {MAX_COORDINATE:g} "
                            "(pixels or metres): not a box")
