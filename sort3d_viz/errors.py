"""The user-facing errors: a mistake in what the user gave, named in one line.

Every error a user can cause derives from ``UserError`` (or is the tracker's ``TrackerInputError``: a bad
setting or bad detections); the CLI prints those as ``error: ...`` with exit 2. Anything else, a plain
``ValueError`` from a bug included, keeps its traceback.
"""

from __future__ import annotations

from tracker.errors import TrackerInputError


class UserError(ValueError):
    """A mistake in what the user gave (a file, a flag, a value); the message names it in one line."""


#: what the CLI reports as the user's mistake (``OSError`` and ``OutputError`` are caught where files are written)
USER_ERRORS = (UserError, TrackerInputError)


class SequenceError(UserError):
    """A user-facing problem with an input file: the message names the file and, where known, the line."""
