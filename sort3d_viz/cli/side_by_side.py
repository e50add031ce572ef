"""Several sequences tracked side by side, one worker process per core, for ``run`` on a folder of them.

Each worker does what ``run`` does to one source (``run.track_source``, handed in) with its printed lines kept,
and this process prints them in the sources' order, under one progress bar over all their frames.
Tracking is the same code on the same inputs, so results files and tables are the same as one after
another. Ctrl-C (or SIGTERM to this process) ends every running sequence as a single run ends: its
frames so far are kept under the interrupted names; no further sequence is started.
"""

from __future__ import annotations

import contextlib
import io
import multiprocessing
import os
import pickle
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

import typer

from .. import interrupts

#: On Linux workers are forked: this process has only opened the sources (no recording exists here, and
#: Rerun forgets its globals in a forked child), and a fork server would import everything again in each
#: worker, 1.2 s before the first frame. Elsewhere (macOS frameworks are not fork-safe) they are spawned.
_START = "fork" if sys.platform.startswith("linux") else "spawn"
_done_frames: Any = None  #: in a worker: the shared count of frames tracked, for the progress bar
_stopping: Any = None  #: in a worker: set once no further sequence is to start
_interrupting: Any = None  #: in a worker: set once the running sequences are to end as interrupted
_ctrl_c = True  #: in a worker: whether a Ctrl-C ends its run (not where the command was started with it ignored)


@dataclass(frozen=True)
class Outcome:
    """What one sequence's run printed, and how it ended (the exit code ``run`` would have given)."""

    stdout: str
    stderr: str
    code: int


def side_by_side(jobs: int, sources: list, streaming: bool) -> int:
    """How many worker processes to use: 1 (here, in turn) for one source, a live viewer or ``--realtime``,
    or sources that cannot travel to another process; else ``jobs``, or one per core for 0."""
    if len(sources) < 2 or streaming or jobs == 1:
        return 1
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    workers = min(jobs or cores, len(sources))
    if workers > 1 and any(src.offers.live for src in sources):
        return 1
    try:
        pickle.dumps(sources[0])
    except Exception:  # noqa: BLE001  (a source holding an open device or stream stays here)
        return 1
    return workers


def _start_worker(done_frames: Any, stopping: Any, interrupting: Any, ctrl_c: bool) -> None:
    """A worker ignores Ctrl-C while idle (it would die with a traceback); each run takes it again, unless the
    command itself ignores it (started by a shell's ``&``), as a single run would."""
    global _done_frames, _stopping, _interrupting, _ctrl_c
    _done_frames, _stopping, _interrupting, _ctrl_c = done_frames, stopping, interrupting, ctrl_c
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    interrupts.install(ctrl_c=False)  # an interrupt that lands in a finaliser is held for the next frame


def _counted(frames: Iterable) -> Iterator:
    """The frames of a worker's run, each one counted for the progress bar in the main process; once the
    main process is interrupted (Ctrl-C, or a signal sent to it alone), the run ends as interrupted."""
    for frame in frames:
        yield frame
        with _done_frames.get_lock():
            _done_frames.value += 1
        if _interrupting.value:
            raise KeyboardInterrupt


def _track(track_source: Callable[..., None], src: Any, request: Any) -> Outcome:
    """One source's run in a worker (``track_source``, what ``run`` does to one source), its lines captured and its exit code kept."""
    out, err = io.StringIO(), io.StringIO()
    if _stopping.value:
        return Outcome("", "", 130)
    code = 0
    for sig in (signal.SIGINT, signal.SIGTERM) if _ctrl_c else (signal.SIGTERM,):
        signal.signal(sig, _interrupt_once)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            track_source(src, request, progress=_counted)
    except typer.Exit as exc:
        code = exc.exit_code
    except KeyboardInterrupt:  # before the run began or after it ended: nothing of it is half written
        code = 130
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    return Outcome(out.getvalue(), err.getvalue(), code)


def _interrupt_once(signum: int, frame: Any) -> None:
    """Ctrl-C or SIGTERM ends a worker's run as interrupted; a second one is ignored, so that the run's
    outputs are completed under their interrupted names."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    interrupts.interrupt()  # (held while numba compiles, then raised at the next frame)


def _show(outcome: Outcome, bar: Any) -> None:
    """A finished sequence's lines, on a line of their own under the progress bar, which is then drawn again."""
    if sys.stderr.isatty():
        sys.stderr.write("\r\x1b[K")
    for stream, text in ((sys.stdout, outcome.stdout), (sys.stderr, outcome.stderr)):
        if text:
            stream.write(text)
            stream.flush()
    with contextlib.suppress(Exception):  # only looks: a bar that cannot redraw is drawn at the next update
        bar.render_progress()


def _broken(names: list[str]) -> Outcome:
    """One line for a pool that lost a worker: the executor then ends the other workers too."""
    return Outcome("", f"error: a worker process died (killed, or out of memory); not finished: {', '.join(names)}. "
                       "Recordings cut off are kept as .partial.<pid>-<n>.rrd or .interrupted.rrd beside where they were going\n", 1)


def run_side_by_side(sources: list, request: Any, workers: int, track_source: Callable[..., None]) -> None:
    """Track ``sources`` on ``workers`` processes with ``track_source(src, request, progress=...)`` (``run``'s, handed
    in so this module need not know ``run``); print each one's lines in order as it is done. The first sequence
    that fails (in the sources' order) gives the exit code, after the running ones have finished."""
    ctx = multiprocessing.get_context(_START)
    done_frames, stopping, interrupting = ctx.Value("q", 0), ctx.Value("b", 0), ctx.Value("b", 0)
    total = sum(max(src.info.length, 0) for src in sources)
    failure = 0
    previous_term = signal.getsignal(signal.SIGTERM)
    ctrl_c = not interrupts.ctrl_c_ignored()
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_start_worker,
                               initargs=(done_frames, stopping, interrupting, ctrl_c))

    def stop_starting(code: int) -> None:
        nonlocal failure
        failure = failure or code
        stopping.value = 1
        for f in futures:
            f.cancel()  # those not begun; one running or done is not touched

    def on_term(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    futures: list[Future] = []
    shown = 0
    try:
        # the longest first, so that no worker is left with a long one at the end; shown in the sources' order
        by_length = sorted(range(len(sources)), key=lambda k: -max(sources[k].info.length, 0))
        submitted = {k: pool.submit(_track, track_source, sources[k], request) for k in by_length}
        futures = [submitted[k] for k in range(len(sources))]
        label = f"{len(sources)} sequences on {workers} processes"
        with typer.progressbar(length=total or None, label=label, file=sys.stderr) as bar:
            counted = 0
            while shown < len(futures):
                try:
                    wait(futures[shown:shown + 1], timeout=0.25)  # the next to show, or a redraw of the bar
                    bar.update(done_frames.value - counted)
                    counted = done_frames.value
                    while shown < len(futures) and futures[shown].done():
                        f = futures[shown]
                        shown += 1
                        if f.cancelled():
                            continue
                        try:
                            outcome = f.result()
                        except BrokenProcessPool:
                            stop_starting(1)
                            unfinished = []
                            for later, src in zip(futures[shown - 1:], sources[shown - 1:]):
                                if later.done() and not later.cancelled() and later.exception() is None:
                                    _show(later.result(), bar)  # finished before the pool broke: shown as usual
                                else:
                                    unfinished.append(src.info.name)
                            _show(_broken(unfinished), bar)
                            shown = len(futures)
                            break
                        _show(outcome, bar)
                        if outcome.code:
                            stop_starting(outcome.code)  # no further sequence starts; those running finish
                except KeyboardInterrupt:  # each running worker ends its run as interrupted, at its next frame
                    interrupting.value = 1  # (or at once: a Ctrl-C in a terminal reaches them as well)
                    stop_starting(130)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        signal.signal(signal.SIGTERM, previous_term)
    if failure:
        raise typer.Exit(failure)
