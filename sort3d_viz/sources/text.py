"""Reading a user's text file: its text, or one error naming it (unreadable, or not text at all)."""

from __future__ import annotations

import stat
from pathlib import Path

from ..errors import SequenceError


#: a documented limit: the largest text file read (MOT20's biggest det.txt is about 30 MB)
MAX_TEXT_BYTES = 1 << 30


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
