"""``sort3d-viz sweep``: sequences x tracker settings from a small TOML grid, one metrics table.

Runs in local processes by default, or on an existing Dask distributed cluster given its
address. Dask because it is a pip install away on every machine, its ``LocalCluster`` makes the
cluster path testable in CI, and its futures API is the same shape as a process pool's; each
job is plain data (``bench.Job``) and returns its results text, so workers need no shared disk.

Grid file::

    sources = ["../shared/data/MOT15/train"]     # anything `run` accepts
    detector = "auto"                            # optional
    [[trackers]]
    name = "depth"
    depth = ["auto", "none"]                     # lists are swept, scalars fixed
    max_age = [10, 15, 30]
    [[trackers]]
    name = "sort2d"
"""

from __future__ import annotations

import itertools
import math
import time
import tomllib
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from tracker import TRACKERS

from .bench import BenchResult, Job, JobResult, Variant, job_key, run_bench
from .errors import SequenceError, UserError
from .sources import open_sources


#: a cluster with no worker at all for this long has lost them: the runs not done are reported as failed
NO_WORKERS_S = 60.0
#: a documented limit: settings in one grid (each is a run per sequence)
MAX_SETTINGS = 10_000


class SweepError(UserError):
    """A grid file that cannot be swept (the message names the file and the key)."""


@dataclass(frozen=True)
class Grid:
    sources: list[str]
    variants: list[Variant]
    detector: str = "auto"


def load_grid(path: Path) -> Grid:
    """Parse and expand a grid file into tracker variants (the cartesian product of list values)."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SweepError(f"{path}: {exc}") from None
    except UnicodeDecodeError as exc:
        raise SweepError(f"{path}: not a text file (byte {exc.start} is not UTF-8)") from None
    sources = data.get("sources")
    if not isinstance(sources, list) or not sources or not all(isinstance(s, str) for s in sources):
        raise SweepError(f"{path}: 'sources' must be a non-empty list of source strings")
    entries = data.get("trackers")
    if not isinstance(entries, list) or not entries:
        raise SweepError(f"{path}: needs at least one [[trackers]] table")
    variants: list[Variant] = []
    for k, entry in enumerate(entries, 1):
        name = entry.get("name")
        if name not in TRACKERS:
            raise SweepError(f"{path}: trackers #{k}: unknown tracker {name!r}; choose from {', '.join(TRACKERS)}")
        known = {f.name: f for f in fields(TRACKERS[name].config)}
        settings = {key: v for key, v in entry.items() if key != "name"}
        for key in settings:
            if key != "depth" and key not in known:
                raise SweepError(f"{path}: trackers #{k} ({name}): no setting {key!r}; it has {', '.join(known)}")
        keys = list(settings)
        values = [v if isinstance(v, list) else [v] for v in settings.values()]
        if empty := [k for k, v in zip(keys, values) if not v]:
            raise SweepError(f"{path}: trackers #{k} ({name}): {empty[0]} = [] sweeps nothing; give it at least one value")
        count = math.prod(len(v) for v in values)
        if len(variants) + count > MAX_SETTINGS:
            raise SweepError(f"{path}: {len(variants) + count:,} settings; a grid holds at most {MAX_SETTINGS:,} "
                             "(for more, search with sort3d-viz tune)")
        for combo in itertools.product(*values):
            chosen = dict(zip(keys, combo))
            depth = str(chosen.pop("depth", "auto"))
            variants.append(Variant(name, depth, tuple(sorted(chosen.items()))))
    here = Path(path).resolve().parent  # paths in the grid are relative to the grid file, not to where it is run from
    sources = [s if s.startswith("synthetic:") or Path(s).is_absolute() else str(here / s) for s in sources]
    return Grid(sources, variants, str(data.get("detector", "auto")))


def process_map(workers: int) -> Callable[[Callable[[Job], JobResult], list[Job]], Iterable[JobResult]]:
    """Jobs on ``workers`` local processes, each result handed on (in order) as soon as it is in, so a sweep
    counts its runs as they finish and an interrupted one keeps them (1 runs them here).

    A worker that dies (killed, out of memory) breaks the pool: the jobs finished are kept, the lost ones
    run once more in a fresh pool, and a job lost twice comes back failed, so the table is still made."""

    def run(fn, jobs):
        if workers <= 1:
            yield from map(fn, jobs)
            return
        pending, lost = list(range(len(jobs))), dict.fromkeys(range(len(jobs)), 0)
        while pending:
            pool = ProcessPoolExecutor(max_workers=workers)
            try:
                futures = {i: pool.submit(fn, jobs[i]) for i in pending}
                left: list[int] = []
                for k, i in enumerate(pending):
                    try:
                        yield futures[i].result()
                    except BrokenProcessPool:
                        lost[i] += 1
                        if lost[i] < 2:
                            left = pending[k:]  # this one and the rest run again in a fresh pool
                            break
                        yield JobResult(jobs[i].variant.label, job_key(jobs[i]), "", None,
                                        error="its worker process died twice (killed, or out of memory)")
                pending = left
            finally:  # an interrupted sweep does not wait for the jobs not started
                pool.shutdown(wait=True, cancel_futures=True)

    return run


def dask_map(address: Any) -> Callable[[Callable[[Job], JobResult], list[Job]], Iterable[JobResult]]:
    """Jobs on an existing Dask distributed cluster: a scheduler address, or a cluster object."""

    def run(fn, jobs):
        try:
            from distributed import Client
        except ImportError as exc:
            raise SweepError("--cluster needs Dask distributed: pip install 'sort3d-viz[cluster]'") from exc
        with Client(address) as client:
            futures = client.map(fn, jobs, pure=False)
            done: dict[int, JobResult] = {}
            alone_since = None  # since when the scheduler has had no worker at all
            while len(done) < len(futures):
                for i, f in enumerate(futures):
                    if i not in done and f.done():
                        done[i] = f.result()
                if len(done) == len(futures):
                    break
                if client.scheduler_info().get("workers"):
                    alone_since = None
                elif alone_since is None:
                    alone_since = time.monotonic()
                elif time.monotonic() - alone_since > NO_WORKERS_S:  # every worker gone: report, do not wait for ever
                    client.cancel([f for i, f in enumerate(futures) if i not in done])
                    for i in range(len(jobs)):
                        done.setdefault(i, JobResult(jobs[i].variant.label, job_key(jobs[i]), "", None,
                                                     error=f"the cluster had no worker left for {NO_WORKERS_S:.0f} s"))
                    break
                time.sleep(0.5)
            return [done[i] for i in range(len(jobs))]

    return run


def run_sweep(grid: Grid, out: Path, workers: int = 1, cluster: Any = None, on_run=None, record: bool = False) -> BenchResult:
    """Run the grid and score it; results are the same whichever way the jobs ran. Ctrl-C keeps the runs that finished, scored.

    With ``record``, every run also writes its recording under ``out/recordings`` from where it
    runs (on a multi-machine cluster, ``out`` must be storage the workers share).
    """
    try:
        sources = [s for spec in grid.sources for s in open_sources(spec)]
    except SequenceError as exc:
        raise SweepError(str(exc)) from None
    mapper = dask_map(cluster) if cluster is not None else process_map(workers)
    return run_bench(sources, grid.variants, out, grid.detector, on_run=on_run, map_jobs=mapper, record=record, keep_on_interrupt=True)
