"""Output files that never destroy an earlier one: written under a name of their own beside the
target and renamed over it only once complete; a run that fails keeps what it wrote, named so."""

from __future__ import annotations

import glob
import itertools
import os
import re
from pathlib import Path

try:
    import fcntl
except ImportError:  # (Windows: the pid in a staged file's name tells its writer instead)
    fcntl = None  # type: ignore[assignment]

#: How a run ended, as the sinks are told when they close.
OUTCOMES = ("done", "failed", "interrupted")

_STAGED = itertools.count(1)  #: numbers this process's staged files apart


def writer_of(target: Path) -> int | None:
    """The pid of a live process staging a file for ``target`` (``StagedFile``), or None.

    A writer holds an advisory lock on its staged file for as long as it writes (``flock``), so files left
    by a run killed outright do not count (the kernel dropped its lock), nor does anything planted under
    a staged name (a link, or a file named after a live pid such as 1). Without ``fcntl`` the pid in the
    name is looked up instead."""
    target = Path(target)
    pattern = re.compile(re.escape(target.stem) + r"\.partial\.(\d+)-\d+" + re.escape(target.suffix) + "$")
    for path in glob.glob(glob.escape(str(target.with_name(target.stem))) + ".partial.*"):
        m = pattern.match(Path(path).name)
        if m and _held(Path(path), int(m.group(1))):
            return int(m.group(1))
    return None


def _held(path: Path, pid: int) -> bool:
    """Whether a live writer holds the staged file at ``path``."""
    if fcntl is None:
        return _alive(pid)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError:  # a link planted there, or gone meanwhile
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(fd)  # (closing drops the shared lock just taken)
    return False


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class OutputError(OSError):
    """An output that cannot be written where asked (the message names the path)."""


def safe_component(name: str) -> str:
    """``name`` (read from an input file, e.g. ``seqinfo.ini``'s ``name=``) as one harmless file name inside the
    output folder: separators, NUL and other odd characters become ``_``, and it never starts with a dot, so
    ``..``, ``/abs/path`` or ``a/../../b`` cannot reach outside the folder."""
    cleaned = "".join(c if c.isalnum() or c in "-_+.," else "_" for c in name)
    cleaned = cleaned.lstrip(".")
    return cleaned or "_"


class StagedFile:
    """A file written at ``<stem>.partial.<pid>-<n><ext>`` beside ``target``: a name of this process's own,
    created exclusively (never through a link planted there) and locked while written, so two runs never
    write into one file.

    A target that a live process is still staging is refused (``OutputError``), whether another run's or
    this run's own (``-o same.rrd --results same.rrd``). ``finish("done")`` renames the file over the target;
    ``finish("failed")`` or ``finish("interrupted")`` renames it to ``<stem>.failed<ext>`` /
    ``<stem>.interrupted<ext>`` and leaves the target alone.
    """

    def __init__(self, target: Path) -> None:
        self.target = Path(target)
        self.final: Path | None = None  #: where the file ended up, once finished
        self.replaced = False  #: whether finishing replaced an earlier file at the target
        if self.target.is_dir():
            raise OutputError(f"{self.target}: is a folder, not a file to write")
        busy = writer_of(self.target)
        if busy is not None:
            who = "this run writes it already" if busy == os.getpid() else f"another run (pid {busy}) is writing it"
            raise OutputError(f"{self.target}: {who}; give each output a name of its own")
        self.temp = self.target.with_name(f"{self.target.stem}.partial.{os.getpid()}-{next(_STAGED)}{self.target.suffix}")
        try:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            self._lock = os.open(self.temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o644)
        except OSError as exc:
            raise OutputError(f"{self.target}: cannot write here ({exc.strerror or exc})") from None
        if fcntl is not None:  # held until finish(): how another run (or this one) sees the target is taken
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)

    def kept_as(self, outcome: str) -> Path:
        """Where the file goes when the run ends with ``outcome``."""
        if outcome == "done":
            return self.target
        return self.target.with_name(f"{self.target.stem}.{outcome}{self.target.suffix}")

    def finish(self, outcome: str = "done") -> Path:
        """Move the written file to its final name (see the class docstring); idempotent."""
        if self.final is not None:
            return self.final
        if outcome not in OUTCOMES:
            raise ValueError(f"unknown outcome {outcome!r}")
        dest = self.kept_as(outcome)
        self.replaced = dest.exists()
        os.replace(self.temp, dest)
        self.final = dest
        os.close(self._lock)
        return dest
