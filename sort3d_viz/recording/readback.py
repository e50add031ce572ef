"""Reading a recording back: one component of one entity, by frame (tests and ``events`` use it)."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from rerun.chunk import RrdReader as _RrdReader

from ..errors import UserError
from .framing import readable


def RrdReader(path: Path) -> _RrdReader:  # noqa: N802  (stands in for Rerun's class)
    """Rerun's reader, on the whole messages of a recording that was cut off mid-write (a run killed with
    SIGKILL, or out of disk space), which Rerun's reader would refuse whole; any other file as it is."""
    with warnings.catch_warnings():  # a file without its footer (an interrupted or failed run) is read by a scan: fine
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        return _RrdReader(readable(Path(path)))


def component_rows(path: Path, entity: str, component: str) -> list[tuple[int, Any]]:
    """Every ``(frame, value)`` row of ``component`` (e.g. ``"Ellipsoids3D:half_sizes"``) at ``entity``.

    Values are plain Python lists (one entry per instance); static rows have frame -1.
    """
    entity = entity if entity.startswith("/") else "/" + entity
    out: list[tuple[int, Any]] = []
    for chunk in RrdReader(Path(path)).stream().filter(content=entity):
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        values = batch.column(component).to_pylist()
        frames = batch.column("frame").to_pylist() if "frame" in batch.schema.names else [-1] * len(values)
        for f, v in zip(frames, values):
            if v is not None:
                out.append((int(f), v))
    return sorted(out, key=lambda row: row[0])


def component_by_frame(path: Path, entity: str, component: str) -> dict[int, Any]:
    """``{frame: value}``: the last value of ``component`` logged at ``entity`` in each frame."""
    return dict(component_rows(path, entity, component))


def entity_paths(path: Path) -> set[str]:
    """All entity paths that hold data in the recording."""
    return {chunk.entity_path for chunk in RrdReader(Path(path)).stream()}


def event_rows(path: Path) -> list[dict[str, Any]]:
    """The events stored in a recording (every tracker lane), oldest first, as plain dicts."""
    rows: list[dict[str, Any]] = []
    for chunk in RrdReader(Path(path)).stream():
        if not chunk.entity_path.endswith(("/events/list", "/events/compare")):
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        cols = {n: batch.column(n).to_pylist() for n in ("frame", "kind", "gt_id", "track", "old_track", "other_gt", "cause", "u", "v", "tracker") if n in names}
        for k in range(batch.num_rows):
            # A frame with several events holds them as instances of one row.
            kinds = cols.get("kind", [None] * batch.num_rows)[k]
            for i in range(len(kinds) if isinstance(kinds, list) else 1):
                row = {n: (v[k][i] if isinstance(v[k], list) else v[k]) for n, v in cols.items()}
                if row.get("kind") is not None:
                    rows.append(row)
    return sorted(rows, key=lambda r: (r["frame"], r.get("tracker", "")))


def recording_id(path: Path) -> str:
    """The recording id of a ``.rrd`` (files sharing it are merged when the viewer opens them together)."""
    stores = [s for s in RrdReader(Path(path)).recordings() if s.kind == "recording"]
    if not stores:
        raise DamagedRecording(f"{path}: holds no recording")
    return stores[0].recording_id


def lane_facts(path: Path) -> dict[str, dict[str, Any]]:
    """``{tracker: {"frames_with_truth": n, "first_frame": f, "sequence": name, "fps": r}}`` for every lane of a
    recording (``sequence`` and ``fps`` only in recordings written since they were added)."""
    facts: dict[str, dict[str, Any]] = {}
    for chunk in RrdReader(Path(path)).stream():
        if not chunk.entity_path.endswith("/events/run"):
            continue
        batch = chunk.to_record_batch()
        if "tracker" not in batch.schema.names:
            continue
        cols = {n: batch.column(n).to_pylist() for n in batch.schema.names if n in ("tracker", "frames_with_truth", "first_frame", "sequence", "fps")}
        first = lambda v: v[0] if isinstance(v, list) else v  # noqa: E731
        kind = {"sequence": str, "fps": float}
        for k in range(batch.num_rows):
            facts[first(cols["tracker"][k])] = {n: kind.get(n, int)(first(v[k]))
                                                for n, v in cols.items() if n != "tracker" and v[k] is not None}
    return facts


def events_and_lanes(path: Path) -> tuple[list[dict[str, Any]], dict[str, dict[str, int]]]:
    """``event_rows`` and ``lane_facts`` of one recording (what ``events``, ``diff`` and ``view`` read)."""
    return event_rows(path), lane_facts(path)


class DamagedRecording(UserError):
    """A file that Rerun's reader cannot read: it raised, or it crashed the process reading it (the message names the file)."""


T = TypeVar("T")


def _child(read: Callable[[Path], Any], path: str, conn: Any) -> None:
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)  # a crash's panic message and backtrace are not the user's to read
    try:
        conn.send((True, read(Path(path))))
    except Exception as exc:  # the reader raises various errors for damaged files
        conn.send((False, f"{type(exc).__name__}: {exc}"))
    conn.close()


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


@contextlib.contextmanager
def _no_code_from_the_working_folder() -> Iterator[None]:
    """Start the fork server (a ``python -c``) without the working folder on its path: a ``signal.py`` there
    would otherwise be imported in place of the standard library's (``PYTHONSAFEPATH``, Python 3.11+)."""
    before = os.environ.get("PYTHONSAFEPATH")
    os.environ["PYTHONSAFEPATH"] = "1"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("PYTHONSAFEPATH", None)
        else:
            os.environ["PYTHONSAFEPATH"] = before


def _started_child(read: Callable[[Path], T], path: str, send: Any) -> multiprocessing.process.BaseProcess:
    """The reading child, from the fork server; spawned afresh where the server cannot start (its socket lives
    under TMPDIR, and a path there longer than AF_UNIX's 107 bytes cannot be bound)."""
    server = multiprocessing.get_context("forkserver")
    server.set_forkserver_preload([__name__])
    with _no_code_from_the_working_folder():
        child = server.Process(target=_child, args=(read, path, send), daemon=True)
        try:
            child.start()
        except OSError:
            child = multiprocessing.get_context("spawn").Process(target=_child, args=(read, path, send), daemon=True)
            child.start()
    return child


def read_isolated(read: Callable[[Path], T], path: Path) -> T:
    """``read(path)`` (a module-level function) in a child process, its result sent back.

    On some damaged files (a flipped byte in an Arrow buffer's length) Rerun's reader panics in a thread of
    its own, and that aborts the whole process, whatever Python catches; in a child, that is one clear error
    (``DamagedRecording``) instead. The child comes from a fork server that has imported the reader already.
    """
    # A cut-off file's whole messages are copied here, not in the child: the child ends without cleaning up.
    try:
        whole = readable(Path(path))
    except OSError:  # no room for the copy: the child reads the file as it is
        whole = Path(path)
    receive, send = multiprocessing.Pipe(duplex=False)
    child = _started_child(read, str(whole.absolute()), send)
    send.close()
    try:
        answer = receive.recv()
    except EOFError:
        answer = None
    finally:
        receive.close()
        child.join()
    if answer is None:
        code = child.exitcode or 0
        how = f"killed by {_signal_name(-code)}" if code < 0 else f"exit {code}"
        raise DamagedRecording(f"{path}: not a readable Rerun recording (Rerun's reader crashed on it: {how})")
    ok, value = answer
    if not ok:
        raise DamagedRecording(f"{path}: not a readable Rerun recording ({value})")
    return value
