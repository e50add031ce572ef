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

import cv2
import numpy as np

from tracker import TRACKERS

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
            raise ValueError(f"{s.info.name}: scoring needs ground truth, and a video, image folder or camera has none "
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
    summary = run_tracker(src, p.tracker, sinks, p.depth, p.detector)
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
        raise ValueError(f"two sequences named {k.split('/')[-1]} in one group cannot be told apart: {' and '.join(where)}")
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
) -> BenchResult:
    """Run every variant on every source (through ``map_jobs``: in turn, or on workers), then score with TrackEval."""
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
    for job, done in zip(jobs, map_jobs(run_job, jobs)):
        if done.error:
            result.failed.setdefault(done.label, {})[done.seq] = done.error
            continue
        out = Path(job.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(done.results)  # a remote worker's file lives on its own machine
        result.timings.setdefault(done.label, {})[done.seq] = done.summary
        if on_run:
            on_run(done.label, done.seq, done.summary)
        group = result.groups[done.seq]
        if group != "none":
            files.setdefault(group, {}).setdefault(done.label, {})[done.seq] = out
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
    return result


def combined(result: BenchResult, variant: str, group: str) -> dict[str, float]:
    """A group's combined metrics for one variant (TrackEval's combination), empty if it was not scored."""
    return result.combined.get(group, {}).get(variant, {})


def write_tables(result: BenchResult, variants: Sequence[Variant], out_dir: Path) -> tuple[Path, Path]:
    """``bench.md`` (per sequence, then each group combined by TrackEval) and ``bench.csv`` (both)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    seqs = sorted(result.groups, key=lambda s: (result.groups[s], s))
    labels = [v.label for v in variants]
    csv_path, md_path = out_dir / "bench.csv", out_dir / "bench.md"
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


def radar_chart(result: BenchResult, variants: Sequence[Variant], path: Path, size: int = 640) -> Path:
    """The seed's radar plot: HOTA, MOTA, IDF1 and (inverted, normalised) IDSW per tracker, averaged over groups."""
    data = {}
    for v in variants:
        per_group = [combined(result, v.label, g) for g in result.combined]
        per_group = [m for m in per_group if m]
        if per_group:
            data[v.label] = {k: float(np.mean([m[k] for m in per_group])) for k in METRICS}
    max_sw = max((v["IDSW"] for v in data.values()), default=1.0) or 1.0
    img = np.full((size, size + 220, 3), 255, np.uint8)
    c, r = (size // 2, size // 2), size // 2 - 60
    axes = ["HOTA", "MOTA", "IDF1", "fewer IDSW"]
    angles = [math.pi / 2 - k * 2 * math.pi / len(axes) for k in range(len(axes))]
    for ring in (0.25, 0.5, 0.75, 1.0):
        pts = [(int(c[0] + ring * r * math.cos(a)), int(c[1] - ring * r * math.sin(a))) for a in angles]
        cv2.polylines(img, [np.array(pts)], True, (210, 210, 210), 1, cv2.LINE_AA)
    for name, a in zip(axes, angles):
        end = (int(c[0] + r * math.cos(a)), int(c[1] - r * math.sin(a)))
        cv2.line(img, c, end, (180, 180, 180), 1, cv2.LINE_AA)
        cv2.putText(img, name, (end[0] - 40, end[1] + (-10 if a > 0 else 25)), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (60, 60, 60), 1, cv2.LINE_AA)
    palette = [(200, 60, 60), (60, 140, 220), (60, 170, 80), (230, 150, 40), (150, 70, 190), (40, 170, 170), (120, 120, 120), (220, 90, 160)]
    for k, (label, m) in enumerate(data.items()):
        vals = [m["HOTA"] / 100, max(m["MOTA"], 0) / 100, m["IDF1"] / 100, 1 - m["IDSW"] / max_sw * 0.9]
        pts = [(int(c[0] + v * r * math.cos(a)), int(c[1] - v * r * math.sin(a))) for v, a in zip(vals, angles)]
        colour = palette[k % len(palette)]
        cv2.polylines(img, [np.array(pts)], True, colour, 2, cv2.LINE_AA)
        cv2.putText(img, label, (size + 10, 40 + 28 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.55, colour, 2, cv2.LINE_AA)
    cv2.imwrite(str(path), img)
    return path
