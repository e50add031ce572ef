"""Reading a user's text file: its text, or one error naming it (unreadable, or not text at all)."""

from __future__ import annotations

from pathlib import Path

from ..errors import SequenceError


def read_text(path: Path) -> str:
    """The file's UTF-8 text; raises SequenceError naming the file when it cannot be read or is not text."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise SequenceError(f"{path}: not a text file (byte {exc.start} is not UTF-8)") from None
    except OSError as exc:
        raise SequenceError(f"{path}: cannot read ({exc.strerror or exc})") from None
