"""``sort3d-viz bench``: sequences x trackers, scored by TrackEval, in one table and one chart.

Every depth-aware tracker also runs with ``--depth none`` (its 2D twin, same lifecycle), so the
gain from depth shows apart from the gain from lifecycle settings; with the ``[peers]`` extra,
roboflow's SORT, ByteTrack, OC-SORT and BoT-SORT run on the same detections. Synthetic scenes are
first written as MOTChallenge folders so that the official evaluator reads them like any sequence.
Sequences are grouped by where they come from (the folder holding them), and each group's row is
TrackEval's own combination over its sequences, as peers report it.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tracker import TRACKERS

from .errors import UserError
from .evaluation import benchmark_kind, score_sequences
from .sources.frames import Source
from .sources.kitti import KittiSequence
from .sources.motchallenge import MOTSequence, write_sequence
from .pipeline import RunSummary, run_tracker
from .results_writer import ResultsWriter
from .runner import plan
from .sources.synthetic import SyntheticSource

METRICS = ("HOTA", "MOTA", "IDF1", "IDSW")


@dataclass(frozen=True)
class Variant:
    """One tracker configuration as it appears in the table, e.g. ``depth`` or ``depth/none``."""

    tracker: str
    depth: str = "auto"
    overrides: tuple[tuple[str, object], ...] = ()

    @property
    def label(self) -> str:
        extra = "".join(f",{k}={v}" for k, v in self.overrides)
        return self.tracker + ("" if self.depth == "auto" else f"/{self.depth}") + extra


def variants_with_ablation(trackers: Sequence[str], ablation: bool = True) -> list[Variant]:
    """The trackers, each depth-aware one followed by its ``--depth none`` twin (peers have none)."""
    out = []
    for t in trackers:
        out.append(Variant(t))
        if ablation and t in TRACKERS and "use_depth" in {f.name for f in dataclasses.fields(TRACKERS[t].config)}:
            out.append(Variant(t, "none"))
    return out


@dataclass
class BenchResult:
    scores: dict[str, dict[str, dict[str, float]]] = field(default_factory=dict)  #: variant -> sequence -> metric
    timings: dict[str, dict[str, RunSummary]] = field(default_factory=dict)  #: variant -> sequence -> run
    groups: dict[str, str] = field(default_factory=dict)  #: sequence -> group, e.g. ``MOT17 train`` or ``KITTI``
    #: group -> variant -> metric: TrackEval's combination over the group's sequences
    combined: dict[str, dict[str, dict[str, float]]] = field(default_factory=dict)
    #: variant -> sequence -> why the run failed (a failed run is reported, never dropped; its variant
    #: is not combined over a group it did not finish)
    failed: dict[str, dict[str, str]] = field(default_factory=dict)
    interrupted: bool = False  #: Ctrl-C cut the runs short: what finished is scored, the rest is missing


def group_of(source: Source) -> str:
    """Sequences are grouped by the dataset and split folders that hold them (``MOT17 train``, ``DanceTrack val``),
    named by the ground truth's layout when the dataset folder does not say it (``MOT17 val`` for ``data/val/SEQ``)."""
    kind = benchmark_kind(source)
    if kind in ("none", "KITTI"):
        return kind
    if source.info.name.startswith("synthetic-"):
        return "synthetic"
    split = source.folder.parent
    dataset = split.parent.name
    return f"{dataset if dataset.lower().startswith(('mot', 'dancetrack')) else kind} {split.name}"


def prepare(sources: Sequence[Source], workdir: Path) -> list[Source]:
    """Synthetic scenes become MOTChallenge folders under ``workdir``; other sources pass through."""
    out: list[Source] = []
    for s in sources:
        if isinstance(s, SyntheticSource):
            folder = workdir / "sequences" / s.info.name
            if not (folder / "gt" / "gt.txt").exists():
                write_sequence(s, folder)
            out.append(MOTSequence(folder))
        elif isinstance(s, (MOTSequence, KittiSequence)):
            out.append(s)
        else:
            raise UserError(f"{s.info.name}: scoring needs ground truth, and a video, image folder or camera has none "
                             "(track it with sort3d-viz run; score sequences with gt/gt.txt)")
    return out


@dataclass(frozen=True)
class Job:
    """One (sequence, tracker variant) run; plain data, so it can travel to another process or machine."""

    kind: str  #: "mot" (a sequence folder) or "kitti"
    path: str  #: the folder, or the KITTI training root
    seq: str  #: the KITTI sequence ("" for a folder)
    variant: Variant
    detector: str
    out: str  #: where the results file goes
    recording: str = ""  #: where the run's .rrd goes, written where the job runs ("" for none)
    #: how the tables name the sequence: its own name, or ``group/name`` where another group has one of that name
    key: str = ""


@dataclass(frozen=True)
class JobResult:
    label: str
    seq: str
    results: str  #: the results file's text (also written to ``Job.out`` by the caller)
    summary: RunSummary | None
    error: str = ""  #: why the run failed ("" when it did not)


def open_job_source(job: Job) -> Source:
    return KittiSequence(Path(job.path), job.seq) if job.kind == "kitti" else MOTSequence(Path(job.path))


def job_sequence(job: Job) -> str:
    """The sequence's name as TrackEval knows it: the KITTI sequence, or the MOTChallenge folder's name."""
    return job.seq or Path(job.path).name


def job_key(job: Job) -> str:
    """The sequence's name in the tables and results folders (see ``Job.key``)."""
    return job.key or job_sequence(job)


def run_job(job: Job) -> JobResult:
    """Run one job where it lands (this process, a pool worker, a cluster worker); a job that fails for its
    own reasons (its data, its settings) comes back as a failed result rather than stopping the others."""
    try:
        return _run_job(job)
    except Exception as exc:  # noqa: BLE001  (a worker boundary: whatever this run hit, the sweep reports it)
        return JobResult(job.variant.label, job_key(job), "", None, error=f"{type(exc).__name__}: {exc}")


def _run_job(job: Job) -> JobResult:
    src = open_job_source(job)
    p = plan(src, job.variant.tracker, dict(job.variant.overrides), job.detector, job.variant.depth)
    out = Path(job.out)
    sinks: list = [ResultsWriter(out, p.results_format, src.info.camera)]
    if job.recording:
        from .recording import RecordingSink  # only runs that record need the Rerun sink

        sinks.append(RecordingSink(Path(job.recording), src.info, job.variant.label))
    # TrackEval scores the rows; the event analysis is for a recording's events alone (a fifth of the run's time)
    summary = run_tracker(src, p.tracker, sinks, p.depth, p.detector, analyse=bool(job.recording))
    return JobResult(job.variant.label, job_key(job), out.read_text(), summary)


def jobs_for(
    sources: Sequence[Source], variants: Sequence[Variant], workdir: Path, detector: str = "auto", record: bool = False
) -> list[Job]:
    """One job per (sequence, variant); with ``record``, each also writes ``recordings/<variant>/<sequence>.rrd``.

    Sequences of one name in several groups (``MOT17/yolox/MOT17-02`` and ``MOT17/valhalf/MOT17-02``) are told
    apart by their group (``MOT17_yolox/MOT17-02``), so neither run overwrites the other's results.
    """
    prepared = prepare(sources, workdir)
    names = [s.seq if isinstance(s, KittiSequence) else s.folder.name for s in prepared]
    keys = [f"{group_of(s).replace(' ', '_')}/{n}" if names.count(n) > 1 else n for s, n in zip(prepared, names)]
    for k in {k for k in keys if keys.count(k) > 1}:
        where = [str(getattr(s, "folder", None) or s.root) for s, key in zip(prepared, keys) if key == k]
        raise UserError(f"two sequences named {k.split('/')[-1]} in one group cannot be told apart: {' and '.join(where)}")
    jobs = []
    for src, name, key in zip(prepared, names, keys):
        kind, path, seq = ("kitti", str(src.root), src.seq) if isinstance(src, KittiSequence) else ("mot", str(src.folder), "")
        for v in variants:
            folder = v.label.replace("/", "-")
            rrd = str(workdir / "recordings" / folder / f"{key}.rrd") if record else ""
            jobs.append(Job(kind, path, seq, v, detector, str(workdir / "results" / folder / f"{key}.txt"), rrd, key if key != name else ""))
    return jobs


def run_bench(
    sources: Sequence[Source],
    variants: Sequence[Variant],
    workdir: Path,
    detector: str = "auto",
    on_run: Callable[[str, str, RunSummary], None] | None = None,
    map_jobs: Callable[[Callable[[Job], JobResult], list[Job]], Iterable[JobResult]] = map,
    record: bool = False,
    keep_on_interrupt: bool = False,
) -> BenchResult:
    """Run every variant on every source (through ``map_jobs``: in turn, or on workers), then score with TrackEval.

    ``keep_on_interrupt``: Ctrl-C stops the runs and what finished is scored (``BenchResult.interrupted``)."""
    result = BenchResult()
    files: dict[str, dict[str, dict[str, Path]]] = {}  # group -> variant -> seq -> results file
    lengths: dict[str, dict[str, int]] = {}
    folders: dict[str, Path] = {}  # sequence -> its ground-truth folder (the KITTI root for KITTI)
    names: dict[str, str] = {}  # sequence key -> the name TrackEval knows it by
    kinds: dict[str, str] = {}  # group -> benchmark
    jobs = jobs_for(sources, variants, workdir, detector, record)
    for job in jobs:
        src = open_job_source(job)
        seq = job_key(job)
        folders[seq], names[seq] = Path(job.path), job_sequence(job)
        result.groups[seq] = group = group_of(src)
        kinds[group] = benchmark_kind(src)
        if group != "none":
            lengths.setdefault(group, {})[seq] = src.info.length
    try:
        for job, done in zip(jobs, map_jobs(run_job, jobs)):
            _take(result, job, done, files, on_run)
    except KeyboardInterrupt:
        if not keep_on_interrupt:
            raise
        result.interrupted = True  # scored as far as it got; the caller says it was cut short
    _score(result, files, lengths, folders, names, kinds)
    return result


def _take(result: BenchResult, job: Job, done: JobResult, files: dict[str, dict[str, dict[str, Path]]],
          on_run: Callable[[str, str, RunSummary], None] | None) -> None:
    """One finished run into the result: its results file written here, its timings, or why it failed."""
    if done.error:
        result.failed.setdefault(done.label, {})[done.seq] = done.error
        return
    out = Path(job.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(done.results)  # a remote worker's file lives on its own machine
    result.timings.setdefault(done.label, {})[done.seq] = done.summary
    group = result.groups[done.seq]
    if group != "none":
        files.setdefault(group, {}).setdefault(done.label, {})[done.seq] = out
    if on_run:  # told last: a Ctrl-C right after the count it prints still finds this run in the table
        on_run(done.label, done.seq, done.summary)  # type: ignore[arg-type]


def _score(result: BenchResult, files: dict[str, dict[str, dict[str, Path]]], lengths: dict[str, dict[str, int]],
           folders: dict[str, Path], names: dict[str, str], kinds: dict[str, str]) -> None:
    """TrackEval over each group's results files: per sequence, and combined where a variant ran the whole group."""
    for group, per_variant in files.items():
        lens = lengths[group]
        complete = {v: f for v, f in per_variant.items() if len(f) == len(lens)}
        # A variant with a failed run in the group is scored on the sequences it finished, never combined over the group.
        batches = [(lens, complete, True)] if complete else []
        batches += [({s: lens[s] for s in f}, {v: f}, False) for v, f in per_variant.items() if v not in complete]
        for seq_lens, variants_files, whole in batches:
            key_of = {names[k]: k for k in seq_lens}  # within a group the names are unique
            scored = score_sequences(kinds[group], {names[k]: folders[k] for k in seq_lens}, {names[k]: n for k, n in seq_lens.items()},
                                     {v: {names[k]: p for k, p in f.items()} for v, f in variants_files.items()})
            for v, per_seq in scored.items():
                for s, m in per_seq.items():
                    if s != "COMBINED_SEQ":
                        result.scores.setdefault(v, {})[key_of[s]] = m
                    elif whole:
                        result.combined.setdefault(group, {})[v] = m


def combined(result: BenchResult, variant: str, group: str) -> dict[str, float]:
    """A group's combined metrics for one variant (TrackEval's combination), empty if it was not scored."""
    return result.combined.get(group, {}).get(variant, {})


def write_tables(result: BenchResult, variants: Sequence[Variant], out_dir: Path, stem: str = "bench") -> tuple[Path, Path]:
    """``<stem>.md`` (per sequence, then each group combined by TrackEval) and ``<stem>.csv`` (both)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    seqs = sorted(result.groups, key=lambda s: (result.groups[s], s))
    labels = [v.label for v in variants]
    csv_path, md_path = out_dir / f"{stem}.csv", out_dir / f"{stem}.md"
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["sequence", "group", "tracker", *METRICS, "DetA", "AssA", "frames", "track_ms_per_frame", "detect_ms_per_frame", "depth_ms_per_frame"])
        for s in seqs:
            for lab in labels:
                m = result.scores.get(lab, {}).get(s)
                if m is None:
                    if s in result.failed.get(lab, {}):
                        w.writerow([s, result.groups[s], lab, *(["failed"] * (len(METRICS) + 2)), "", "", "", ""])
                    continue
                t = result.timings[lab][s]
                w.writerow([s, result.groups[s], lab, *(f"{m[k]:.3f}" for k in METRICS), f"{m['DetA']:.3f}", f"{m['AssA']:.3f}",
                            t.frames, f"{t.ms_per_frame('track'):.3f}", f"{t.ms_per_frame('detect'):.3f}", f"{t.ms_per_frame('depth'):.3f}"])
        for g in sorted(result.combined):
            for lab in labels:
                m = combined(result, lab, g)
                if m:
                    runs = [result.timings[lab][s] for s in seqs if result.groups[s] == g and s in result.timings.get(lab, {})]
                    frames = sum(t.frames for t in runs)
                    ms = {st: 1000.0 * sum(t.timings.get(st, 0.0) for t in runs) / max(frames, 1) for st in ("track", "detect", "depth")}
                    w.writerow([f"{g} combined", g, lab, *(f"{m[k]:.3f}" for k in METRICS), f"{m['DetA']:.3f}", f"{m['AssA']:.3f}",
                                frames, f"{ms['track']:.3f}", f"{ms['detect']:.3f}", f"{ms['depth']:.3f}"])
    lines = ["| sequence | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    lines.insert(0, "Cells: HOTA / MOTA / IDF1 / IDSW (TrackEval). A group's row is TrackEval's combination over its sequences.\n")

    def cell(m: dict[str, float]) -> str:
        return f"{m['HOTA']:.1f} / {m['MOTA']:.1f} / {m['IDF1']:.1f} / {m['IDSW']:.0f}" if m else "–"

    def seq_cell(lab: str, s: str) -> str:
        return "**failed**" if s in result.failed.get(lab, {}) else cell(result.scores.get(lab, {}).get(s, {}))

    for s in seqs:
        lines.append(f"| {s} | " + " | ".join(seq_cell(lab, s) for lab in labels) + " |")
    for g in sorted(result.combined):
        lines.append(f"| **{g} combined** | " + " | ".join(cell(combined(result, lab, g)) for lab in labels) + " |")
    failures = [(lab, s, why) for lab in labels for s, why in sorted(result.failed.get(lab, {}).items())]
    if failures:
        lines += ["", f"{len(failures)} run(s) failed (not combined over their group):"]
        lines += [f"- {lab} on {s}: {why}" for lab, s, why in failures]
    md_path.write_text("\n".join(lines) + "\n")
    return md_path, csv_path


#: the radar's axes: TrackEval's scores, and the ID switches turned so that outward is better
RADAR_AXES = ("HOTA", "MOTA", "IDF1", "fewer IDSW")


def radar_values(m: dict[str, float], most_switches: float) -> list[float]:
    """One tracker's point on each radar axis, 0 to 100: the scores as they are (MOTA below 0 at 0), and
    ``100 (1 - IDSW / most)`` with ``most`` the most switches of any tracker in the group (the worst sits at 0)."""
    sw = 100.0 * (1.0 - m["IDSW"] / most_switches) if most_switches > 0 else 100.0
    return [m["HOTA"], max(m["MOTA"], 0.0), m["IDF1"], sw]


def radar_chart(result: BenchResult, variants: Sequence[Variant], path: Path) -> Path:
    """The seed's radar plot, one per group (TrackEval's combination over its sequences), a colour per tracker
    of 20, the scale on the rings and the switches' normalisation in the caption."""
    import matplotlib

    matplotlib.use("Agg")  # files only: no display
    import matplotlib.pyplot as plt

    groups = sorted(g for g in result.combined if any(result.combined[g].get(v.label) for v in variants))
    labels = [v.label for v in variants]
    colours = list(plt.get_cmap("tab10").colors) + list(plt.get_cmap("tab20").colors[1::2])  # 20 apart, the 10 strongest first
    n = max(len(groups), 1)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig = plt.figure(figsize=(4.2 * cols + 2.6, 4.2 * rows + 0.8))
    angles = np.linspace(0.0, 2 * np.pi, len(RADAR_AXES), endpoint=False)
    handles = {}
    for k, group in enumerate(groups):
        ax = fig.add_subplot(rows, cols, k + 1, projection="polar")
        per = result.combined[group]
        most = max((per[lab]["IDSW"] for lab in labels if per.get(lab)), default=0.0)
        for j, lab in enumerate(labels):
            m = per.get(lab)
            if not m:
                continue
            vals = radar_values(m, most)
            (line,) = ax.plot(np.r_[angles, angles[:1]], vals + vals[:1], color=colours[j % len(colours)], linewidth=1.6)
            handles[lab] = line
        ax.set_xticks(angles, RADAR_AXES)
        ax.set_ylim(0, 100)
        ax.set_yticks([25, 50, 75, 100], ["25", "50", "75", "100"], fontsize=7, color="grey")
        seqs = sum(1 for s in result.groups.values() if s == group)
        ax.set_title(f"{group} ({seqs} sequence{'s' if seqs != 1 else ''})", fontsize=10, pad=14)
    fig.legend([handles[lab] for lab in labels if lab in handles], [lab for lab in labels if lab in handles],
               loc="center right", fontsize=8, frameon=False)
    fig.suptitle("TrackEval per group: HOTA, MOTA, IDF1 (0-100, outward is better)", fontsize=11)
    fig.text(0.01, 0.01, "fewer IDSW = 100 (1 - IDSW / the most IDSW of any tracker in that group): the worst sits at 0",
             fontsize=8, color="dimgrey")
    fig.tight_layout(rect=(0, 0.03, 1 - 2.4 / (4.2 * cols + 2.6), 0.95))
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
