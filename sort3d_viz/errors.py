"""The user-facing error of the readers: a problem with an input file, named in one line."""

from __future__ import annotations


class SequenceError(ValueError):
    """A user-facing problem with an input file: the message names the file and, where known, the line."""
