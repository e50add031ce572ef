"""``sort3d-viz eval``: TrackEval's scores for results files."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import SequenceError
from .common import app, fail


BENCHMARKS = ("auto", "MOT15", "MOT16", "MOT17", "MOT20", "KITTI")  #: what TrackEval can be told the ground truth is


@app.command("eval")


def eval_cmd(
    gt: Path = typer.Argument(..., help="Ground truth: a MOTChallenge sequence folder, a folder of them, or a KITTI training root."),
    results: list[Path] = typer.Argument(..., help="Results: a file (one sequence) or a folder of <sequence>.txt, one per tracker; named after the file or folder."),
    benchmark: str = typer.Option("auto", help="MOT15, MOT16, MOT17, MOT20 or KITTI; auto reads the ground truth's layout."),
    kitti_3d: bool = typer.Option(False, "--kitti-3d", help="KITTI: also match by 3D centre distance (within 1 m for CLEAR)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
    as_csv: bool = typer.Option(False, "--csv", help="Print CSV instead of a table."),
) -> None:
    """HOTA (DetA, AssA, LocA), MOTA, MOTP, IDF1, IDSW, MT, ML and Frag, computed by TrackEval."""
    import json

    from ..evaluation import SCORES, EvaluationError, evaluate, evaluate_kitti, evaluate_kitti_3d
    from ..sources.kitti import kitti_sequences
    from ..sources.motchallenge import gt_layout, is_sequence_folder, read_seqinfo

    if benchmark not in BENCHMARKS:
        fail(f"--benchmark {benchmark!r}: choose {', '.join(BENCHMARKS)}")
    if not gt.exists():
        fail(f"{gt}: no such ground-truth folder")
    if not gt.is_dir():
        hint = f" (the sequence folder is {gt.parent.parent})" if gt.name == "gt.txt" and gt.parent.name == "gt" else ""
        fail(f"{gt}: give the ground truth's folder, not a file{hint}")
    kitti = (gt / "label_02").is_dir()
    if kitti:
        seqs = {}
        seqmap = gt.parent / "evaluate_tracking.seqmap.val"
        official = {ln.split()[0]: int(ln.split()[3]) for ln in seqmap.read_text().splitlines() if ln.strip()} if seqmap.exists() else {}
        for seq in kitti_sequences(gt) or sorted(p.stem for p in (gt / "label_02").glob("*.txt")):
            rows = (gt / "label_02" / f"{seq}.txt").read_text().splitlines()
            seqs[seq] = official.get(seq, 1 + max((int(r.split()[0]) for r in rows if r.strip()), default=0))
        root = gt
    else:
        folders = [gt] if is_sequence_folder(gt) else sorted(p for p in gt.iterdir() if is_sequence_folder(p))
        try:
            seqs = {f.name: read_seqinfo(f).length for f in folders if read_seqinfo(f) is not None}
        except SequenceError as exc:
            fail(str(exc))
        if not seqs:
            fail(f"{gt}: no sequence with seqinfo.ini and gt/gt.txt")
        root = gt.parent if is_sequence_folder(gt) else gt
    files: dict[str, dict[str, Path]] = {}
    for r in results:
        if not r.exists():
            fail(f"{r}: no such results file or folder")
        name = r.stem if r.is_file() else (r.parent.name if r.name == "data" else r.name)
        if r.is_file():
            if len(seqs) != 1:
                fail(f"{r}: a single results file needs a single ground-truth sequence; pass a folder of <sequence>.txt")
            files[name] = {next(iter(seqs)): r}
        else:
            files[name] = {s: r / f"{s}.txt" for s in seqs if (r / f"{s}.txt").exists()}
    wanted = set.intersection(*(set(v) for v in files.values()))
    if not wanted:
        fail("no sequence has results from every tracker")
    seqs = {s: n for s, n in seqs.items() if s in wanted}
    files = {t: {s: p for s, p in v.items() if s in wanted} for t, v in files.items()}
    if benchmark == "auto":
        benchmark = "KITTI" if kitti else (gt_layout(root / next(iter(seqs)) / "gt" / "gt.txt") or "MOT15")
    try:
        if benchmark == "KITTI":
            scores = {f"{t} (2D)": v for t, v in evaluate_kitti(root, seqs, files).items()}
            if kitti_3d:
                scores.update({f"{t} (3D)": v for t, v in evaluate_kitti_3d(root, seqs, files).items()})
        else:
            scores = evaluate(root, seqs, files, benchmark=benchmark)
    except (EvaluationError, OSError) as exc:
        fail(str(exc))
    except Exception as exc:  # TrackEval's own errors name the bad file or frame
        fail(f"TrackEval could not score these results: {str(exc).splitlines()[0]}")
    for t, per in scores.items():  # results of another sequence fit the frames but not the people: say so
        for s, m in per.items():
            if s != "COMBINED_SEQ" and m["DetA"] < 5.0 and m["HOTA"] < 5.0:
                typer.echo(f"warning: {t} on {s}: its boxes hardly meet the ground truth (DetA {m['DetA']:.1f}); "
                           "are these results of this sequence?", err=True)
    if as_json:
        typer.echo(json.dumps(scores, indent=2))
        return
    rows = [(t, s, m) for t, per in scores.items() for s, m in per.items()]
    if as_csv:
        typer.echo("tracker,sequence," + ",".join(SCORES))
        for t, s, m in rows:
            typer.echo(f"{t},{s}," + ",".join(f"{m[k]:.3f}" for k in SCORES))
        return
    typer.echo(f"{'tracker':<20} {'sequence':<24} " + " ".join(f"{k:>7}" for k in SCORES))
    for t, s, m in rows:
        typer.echo(f"{t:<20} {s:<24} " + " ".join(f"{m[k]:>7.2f}" if k not in ("IDSW", "MT", "ML", "Frag") else f"{m[k]:>7.0f}" for k in SCORES))
