"""``sort3d-viz tune``: a tracker's settings searched with Optuna's TPE, scored by TrackEval, checked on held-out data.

Each trial is one setting of the searched parameters, run on every tuning sequence through the
same jobs and engine as ``sweep`` (local processes, or a Dask cluster) and scored by TrackEval's
combination over each group of sequences. The study lives in a SQLite file, so a killed tune picks
up where it stopped: a trial that was running is marked failed and its setting asked for again.
Each batch of trials draws from a sampler seeded with the seed and the number of trials done, so a
resumed study asks for what an uninterrupted one would have. The first trial is the tracker's
defaults (when they lie in the searched ranges), so what it reports is never worse than them on the
sequences it tuned on. Afterwards, the best setting and the
defaults run on the tuning sequences and on the ``--check`` ones (not tuned on), side by side.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tracker import TRACKERS

from .errors import UserError
from .bench import BenchResult, Job, JobResult, Variant, prepare, run_bench
from .sources.frames import Source

#: what ``tune`` searches when no ``--param`` is given: name -> (low, high, step); ints where both ends are ints
SPACES: dict[str, dict[str, tuple[float, float, float]]] = {
    "depth": {
        "high_score": (0.3, 0.8, 0.01), "birth_score": (0.4, 0.9, 0.01), "iou_threshold": (0.05, 0.5, 0.01),
        "metric_gate": (4.0, 20.0, 0.1), "metric_weight": (0.3, 0.95, 0.01), "score_weight": (0.0, 2.0, 0.01),
        "max_age_seconds": (0.5, 4.0, 0.1), "max_age_occluded_seconds": (1.0, 6.0, 0.1), "min_hits": (1, 5, 1),
    },
    "sort2d": {"max_age": (1, 30, 1), "min_hits": (1, 5, 1), "iou_threshold": (0.05, 0.6, 0.01)},
}

#: the scores a tune can maximise
OBJECTIVES = ("HOTA", "IDF1", "MOTA", "AssA")
STUDY_NAME = "sort3d-tune"


class TuneError(UserError):
    """A tune that cannot run as asked (the message says which option)."""


@dataclass(frozen=True)
class Param:
    """One searched setting: its range and the step between values tried."""

    name: str
    low: float
    high: float
    step: float

    @property
    def integer(self) -> bool:
        return all(float(v).is_integer() for v in (self.low, self.high, self.step))


def search_space(tracker: str, specs: Sequence[str] = ()) -> list[Param]:
    """The tracker's default space, or ``NAME=LOW:HIGH`` (``:STEP`` optional) specs, checked against its settings."""
    if tracker not in TRACKERS:
        raise TuneError(f"unknown tracker {tracker!r}; tune one of {', '.join(TRACKERS)}")
    known = {f.name: f for f in dataclasses.fields(TRACKERS[tracker].config)}
    if not specs:
        if tracker not in SPACES:
            raise TuneError(f"{tracker} has no default search space: give --param NAME=LOW:HIGH (settings: {', '.join(known)})")
        return [Param(n, *r) for n, r in SPACES[tracker].items()]
    out = []
    for spec in specs:
        name, _, rng = spec.partition("=")
        name = name.strip()
        if name not in known:
            raise TuneError(f"--param {spec!r}: {tracker} has no setting {name!r}; it has {', '.join(known)}")
        parts = rng.split(":")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values) or values[0] >= values[1] or (len(values) == 3 and values[2] <= 0):
            raise TuneError(f"--param {spec!r}: give NAME=LOW:HIGH or NAME=LOW:HIGH:STEP with LOW < HIGH and STEP > 0")
        low, high = values[:2]
        step = values[2] if len(values) == 3 else (1.0 if low.is_integer() and high.is_integer() and known[name].type in ("int", int, "int | None") else (high - low) / 100)
        out.append(Param(name, low, high, step))
    return out


def defaults_in(tracker: str, space: Sequence[Param]) -> dict[str, Any]:
    """The tracker's default value of each searched setting, where it is a number inside the searched range."""
    config = TRACKERS[tracker].config()
    values = {p.name: getattr(config, p.name) for p in space}
    ok = all(isinstance(v, (int, float)) and not isinstance(v, bool) and p.low <= v <= p.high for p, v in zip(space, values.values()))
    return values if ok else {}


def _suggest(trial: Any, p: Param) -> float | int:
    if p.integer:
        return trial.suggest_int(p.name, int(p.low), int(p.high), step=int(p.step))
    return trial.suggest_float(p.name, p.low, p.high, step=p.step)


@dataclass
class TuneResult:
    best: dict[str, Any]  #: the best setting found
    best_value: float
    trials: int  #: trials completed in the study (resumed ones included)
    importance: dict[str, float]  #: each parameter's share of the objective's variation (Optuna's fANOVA)
    on_tuned: BenchResult  #: defaults and the best setting on the tuning sequences ...
    on_check: BenchResult | None  #: ... and on the --check ones
    seconds: float = 0.0


def objective_value(result: BenchResult, variant: Variant, metric: str, groups: Sequence[str]) -> float | None:
    """The mean over groups of TrackEval's combined ``metric`` for one variant; None if a run of it failed."""
    if variant.label in result.failed:
        return None
    values = [result.combined.get(g, {}).get(variant.label, {}).get(metric) for g in groups]
    return None if any(v is None for v in values) else float(sum(values) / len(values))  # type: ignore[arg-type]


class Tuner:
    """A resumable Optuna study of one tracker's settings on some sequences."""

    def __init__(self, sources: Sequence[Source], tracker: str, space: Sequence[Param], out: Path, metric: str = "HOTA",
                 depth: str = "auto", detector: str = "auto", seed: int = 0,
                 map_jobs: Callable[[Callable[[Job], JobResult], list[Job]], Iterable[JobResult]] = map, batch: int = 1) -> None:
        import optuna

        if metric not in OBJECTIVES:
            raise TuneError(f"--objective {metric!r}: choose from {', '.join(OBJECTIVES)}")
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self.optuna = optuna
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.sources = prepare(sources, self.out)  # synthetic scenes become sequence folders TrackEval reads
        self.tracker, self.space, self.metric = tracker, list(space), metric
        self.depth, self.detector, self.seed, self.map_jobs, self.batch = depth, detector, seed, map_jobs, max(1, batch)
        self.storage = f"sqlite:///{(self.out / 'study.db').resolve()}"
        what = {"tracker": tracker, "metric": metric, "depth": depth, "detector": detector, "seed": seed,
                "sources": sorted(s.info.name for s in self.sources), "space": [list(dataclasses.astuple(p)) for p in self.space]}
        study = optuna.create_study(study_name=STUDY_NAME, storage=self.storage, direction="maximize", load_if_exists=True)
        stored = study.user_attrs.get("what")
        if stored is None:
            study.set_user_attr("what", what)
            if start := defaults_in(tracker, self.space):
                study.enqueue_trial(start)  # the first trial is the defaults: the best found is never below them
        elif stored != json.loads(json.dumps(what)):  # (as stored: tuples come back as lists)
            raise TuneError(f"{self.out / 'study.db'} holds a study of other settings or sequences; give another --out "
                            "(or delete it to start over)")
        for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)  # left running by a tune that was stopped
        self.started = time.perf_counter()

    def _study(self):
        done = self.completed()
        sampler = self.optuna.samplers.TPESampler(seed=self.seed + done)  # what an uninterrupted study would draw next
        return self.optuna.load_study(study_name=STUDY_NAME, storage=self.storage, sampler=sampler)

    def completed(self) -> int:
        study = self.optuna.load_study(study_name=STUDY_NAME, storage=self.storage)
        return len(study.get_trials(deepcopy=False, states=(self.optuna.trial.TrialState.COMPLETE,)))

    def variant(self, params: dict[str, Any]) -> Variant:
        return Variant(self.tracker, self.depth, tuple(sorted(params.items())))

    def run(self, n_trials: int, on_trial: Callable[[int, float | None, float], None] | None = None) -> None:
        """Run trials until the study holds ``n_trials`` completed ones; ``on_trial(done, value, best)`` after each."""
        work = self.out / "trials"
        while (done := self.completed()) < n_trials:
            study = self._study()
            trials = [study.ask() for _ in range(min(self.batch, n_trials - done))]
            variants = [self.variant({p.name: _suggest(t, p) for p in self.space}) for t in trials]
            result = run_bench(self.sources, variants, work, self.detector, map_jobs=self.map_jobs)
            groups = sorted(set(result.groups.values()) - {"none"})
            for t, v in zip(trials, variants):
                value = objective_value(result, v, self.metric, groups)
                if value is None:
                    study.tell(t, state=self.optuna.trial.TrialState.FAIL)
                else:
                    study.tell(t, value)
                if on_trial is not None:
                    best = study.best_value if any(x.state.is_finished() and x.value is not None for x in study.get_trials(deepcopy=False)) else float("nan")
                    on_trial(self.completed(), value, best)

    def result(self, check: Sequence[Source] = ()) -> TuneResult:
        """The best setting, the parameters' importance, and defaults against the best on every sequence given."""
        study = self.optuna.load_study(study_name=STUDY_NAME, storage=self.storage)
        try:
            importance = dict(self.optuna.importance.get_param_importances(study))
        except (RuntimeError, ValueError):  # too few trials, or a parameter that never varied
            importance = {}
        best = dict(study.best_params)
        default, tuned = Variant(self.tracker, self.depth), self.variant(best)
        on_tuned = run_bench(self.sources, [default, tuned], self.out / "final" / "tuned", self.detector, map_jobs=self.map_jobs)
        on_check = run_bench(prepare(check, self.out), [default, tuned], self.out / "final" / "check", self.detector,
                             map_jobs=self.map_jobs) if check else None
        return TuneResult(best, float(study.best_value), self.completed(), importance, on_tuned, on_check, time.perf_counter() - self.started)


def report(result: TuneResult, tracker: str, metric: str, depth: str = "auto") -> tuple[str, list[str]]:
    """The tune's Markdown (best settings, importance, defaults against the best on each group) and its warnings."""
    depth_opt = "" if depth == "auto" else f" --depth {depth}"
    best_set = " ".join(f"--set {k}={v:g}" if isinstance(v, float) else f"--set {k}={v}" for k, v in sorted(result.best.items()))
    lines = [f"best {metric} {result.best_value:.2f} after {result.trials} trials ({result.seconds:.0f} s)", "",
             f"best settings: `sort3d-viz run SEQ -t {tracker}{depth_opt} {best_set}`", ""]
    if result.importance:
        lines += ["importance (Optuna's fANOVA): " + ", ".join(f"{k} {v:.2f}" for k, v in result.importance.items()), ""]
    names = ("HOTA", "IDF1", "MOTA", "IDSW")
    lines += ["| sequences | group | " + " | ".join(f"{m} default → tuned" for m in names) + " |", "|---|---|" + "---|" * len(names)]
    warnings = []
    default = Variant(tracker, depth).label
    for kind, bench in (("tuned on", result.on_tuned), ("checked on", result.on_check)):
        if bench is None:
            continue
        for group, per_variant in sorted(bench.combined.items()):
            labels = [v for v in per_variant if v != default]
            if default not in per_variant or not labels:
                continue
            tuned = labels[0]
            a, b = per_variant[default], per_variant[tuned]
            n = sum(1 for g in bench.groups.values() if g == group)
            cells = [f"{a[m]:.0f} → {b[m]:.0f}" if m == "IDSW" else f"{a[m]:.2f} → {b[m]:.2f}" for m in names]
            lines.append(f"| {kind} | {group} ({n}) | " + " | ".join(cells) + " |")
            if kind == "checked on" and b[metric] < a[metric]:
                warnings.append(f"warning: on {group} (not tuned on) the tuned setting scores {metric} {b[metric]:.2f} against "
                                f"the defaults' {a[metric]:.2f}: it does not carry over")
    return "\n".join(lines), warnings
