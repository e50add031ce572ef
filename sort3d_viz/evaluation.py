"""HOTA / CLEAR / Identity scores computed by TrackEval itself on MOTChallenge-layout files.

TrackEval is the standard; we drive its MotChallenge2DBox dataset rather than re-implementing
it, so the numbers are the official ones.
"""

from __future__ import annotations

import contextlib
import io
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np

from .errors import UserError
from .sources.frames import Source
from .sources.results import ResultsError, read_results

#: Scores reported per sequence (TrackEval's names; HOTA-family values are percentages here).
SCORES = ("HOTA", "DetA", "AssA", "LocA", "MOTA", "MOTP", "IDF1", "IDSW", "MT", "ML", "Frag")


class EvaluationError(RuntimeError):
    """Evaluation could not run (missing TrackEval, missing files)."""


def _trackeval():
    try:
        # TrackEval 1.3 still refers to aliases that numpy 2 removed.
        for alias, value in (("float", float), ("int", int), ("bool", bool)):
            if alias not in np.__dict__:
                setattr(np, alias, value)
        import trackeval
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise EvaluationError("evaluation needs TrackEval, a dependency of sort3d-viz: pip install -e . (or pip install trackeval)") from exc
    return trackeval


def _run(te, dataset) -> dict:
    eval_config = {
        "USE_PARALLEL": False, "PRINT_RESULTS": False, "PRINT_CONFIG": False, "TIME_PROGRESS": False,
        "OUTPUT_SUMMARY": False, "OUTPUT_DETAILED": False, "PLOT_CURVES": False, "DISPLAY_LESS_PROGRESS": True,
        "OUTPUT_EMPTY_CLASSES": False, "RETURN_ON_ERROR": False, "BREAK_ON_ERROR": True,
    }
    metrics = [te.metrics.HOTA(), te.metrics.CLEAR({"PRINT_CONFIG": False}), te.metrics.Identity({"PRINT_CONFIG": False})]
    with contextlib.redirect_stdout(io.StringIO()):
        out, _ = te.Evaluator(eval_config).evaluate([dataset], metrics)
    return next(iter(out.values()))


def check_results_file(path: Path, length: int, kitti: bool = False) -> None:
    """Raise EvaluationError naming the file and line of the first row TrackEval would choke on
    (the rules are ``sources.results.read_results``'s, the reader results lanes use too)."""
    try:
        read_results(Path(path), length, "kitti" if kitti else "mot")
    except ResultsError as exc:
        raise EvaluationError(str(exc)) from None


def _stage_results(results: Mapping[str, Mapping[str, Path]], trackers_dir: Path, seq_lengths: Mapping[str, int], kitti: bool = False) -> None:
    for tracker, per_seq in results.items():
        d = trackers_dir / tracker / "data"
        d.mkdir(parents=True)
        for seq, path in per_seq.items():
            check_results_file(Path(path), seq_lengths[seq], kitti)
            shutil.copy(path, d / f"{seq}.txt")


def _scores(raw: dict) -> dict[str, dict[str, dict[str, float]]]:
    scores: dict[str, dict[str, dict[str, float]]] = {}
    for tracker, per_seq in raw.items():
        scores[tracker] = {}
        for seq, by_class in per_seq.items():
            r = by_class["pedestrian"]
            h, c, i = r["HOTA"], r["CLEAR"], r["Identity"]
            scores[tracker][seq] = {
                "HOTA": 100 * float(h["HOTA"].mean()), "DetA": 100 * float(h["DetA"].mean()),
                "AssA": 100 * float(h["AssA"].mean()), "LocA": 100 * float(h["LocA"].mean()),
                "MOTA": 100 * float(c["MOTA"]), "MOTP": 100 * float(c["MOTP"]), "IDF1": 100 * float(i["IDF1"]),
                "IDSW": float(c["IDSW"]), "MT": float(c["MT"]), "ML": float(c["ML"]), "Frag": float(c["Frag"]),
            }
    return scores


def evaluate_kitti(
    kitti_root: Path, seq_lengths: Mapping[str, int], results: Mapping[str, Mapping[str, Path]]
) -> dict[str, dict[str, dict[str, float]]]:
    """KITTI pedestrians (2D boxes, DontCare regions ignored) with TrackEval's Kitti2DBox."""
    te = _trackeval()
    with tempfile.TemporaryDirectory(prefix="sort3d-eval-") as tmp:
        gt = Path(tmp) / "gt"
        (gt / "label_02").mkdir(parents=True)
        for seq in seq_lengths:
            shutil.copy(Path(kitti_root) / "label_02" / f"{seq}.txt", gt / "label_02" / f"{seq}.txt")
        (gt / "evaluate_tracking.seqmap.training").write_text(
            "".join(f"{seq} empty 000000 {n:06d}\n" for seq, n in seq_lengths.items())
        )
        trackers_dir = Path(tmp) / "trackers"
        _stage_results(results, trackers_dir, seq_lengths, kitti=True)
        dataset = te.datasets.Kitti2DBox({
            "GT_FOLDER": str(gt), "TRACKERS_FOLDER": str(trackers_dir), "OUTPUT_FOLDER": str(Path(tmp) / "out"),
            "TRACKERS_TO_EVAL": list(results), "CLASSES_TO_EVAL": ["pedestrian"], "SPLIT_TO_EVAL": "training",
            "PRINT_CONFIG": False,
        })
        return _scores(_run(te, dataset))


def evaluate_kitti_3d(
    kitti_root: Path, seq_lengths: Mapping[str, int], results: Mapping[str, Mapping[str, Path]], max_distance: float = 2.0
) -> dict[str, dict[str, dict[str, float]]]:
    """KITTI pedestrians matched by 3D centre distance instead of box overlap.

    Similarity is ``max(0, 1 - d / max_distance)`` between a label's and a track's bottom-centre
    location (camera metres), fed to TrackEval's own HOTA, CLEAR and Identity code: CLEAR's 0.5
    similarity threshold then means within 1 m. Tracks without a 3D location never match.
    """
    from .sources.kitti import read_kitti_rows

    te = _trackeval()
    metrics = [te.metrics.HOTA(), te.metrics.CLEAR({"PRINT_CONFIG": False}), te.metrics.Identity({"PRINT_CONFIG": False})]
    raw: dict = {}
    for tracker, per_seq in results.items():
        for seq, path in per_seq.items():
            check_results_file(Path(path), seq_lengths[seq], kitti=True)
        raw[tracker] = {}
        for seq, length in seq_lengths.items():
            gt = read_kitti_rows(Path(kitti_root) / "label_02" / f"{seq}.txt")
            tr = read_kitti_rows(Path(per_seq[seq]))
            gt_map: dict[int, int] = {}
            tr_map: dict[int, int] = {}
            data = {"gt_ids": [], "tracker_ids": [], "similarity_scores": [], "num_timesteps": length}
            for t in range(length):
                g_ids, g_loc = gt.get(t, (np.empty(0, int), np.empty((0, 3))))
                t_ids, t_loc = tr.get(t, (np.empty(0, int), np.empty((0, 3))))
                d = np.linalg.norm(g_loc[:, None, :] - t_loc[None, :, :], axis=-1) if len(g_ids) and len(t_ids) else np.zeros((len(g_ids), len(t_ids)))
                sim = np.clip(1.0 - d / max_distance, 0.0, 1.0)
                sim[:, (np.abs(t_loc) >= 999).any(axis=1)] = 0.0
                data["gt_ids"].append(np.array([gt_map.setdefault(int(i), len(gt_map)) for i in g_ids], int))
                data["tracker_ids"].append(np.array([tr_map.setdefault(int(i), len(tr_map)) for i in t_ids], int))
                data["similarity_scores"].append(sim)
            data.update(
                num_gt_ids=len(gt_map), num_tracker_ids=len(tr_map),
                num_gt_dets=sum(len(x) for x in data["gt_ids"]), num_tracker_dets=sum(len(x) for x in data["tracker_ids"]),
            )
            raw[tracker][seq] = {"pedestrian": {m.get_name(): m.eval_sequence(data) for m in metrics}}
        combined = {m.get_name(): m.combine_sequences({s: raw[tracker][s]["pedestrian"][m.get_name()] for s in seq_lengths}) for m in metrics}
        raw[tracker]["COMBINED_SEQ"] = {"pedestrian": combined}
    return _scores(raw)


def evaluate(
    gt_root: Path,
    seq_lengths: Mapping[str, int],
    results: Mapping[str, Mapping[str, Path]],
    benchmark: str = "MOT17",
) -> dict[str, dict[str, dict[str, float]]]:
    """Score ``results[tracker][seq] = path`` against ``gt_root/<seq>/gt/gt.txt``.

    Returns ``scores[tracker][seq][name]`` with HOTA-family and MOTA/IDF1 values in percent and
    a ``COMBINED_SEQ`` entry over all sequences.
    """
    te = _trackeval()
    with tempfile.TemporaryDirectory(prefix="sort3d-eval-") as tmp:
        trackers_dir = Path(tmp) / "trackers"
        _stage_results(results, trackers_dir, seq_lengths)
        dataset = te.datasets.MotChallenge2DBox({
            "GT_FOLDER": str(gt_root),
            "TRACKERS_FOLDER": str(trackers_dir),
            "OUTPUT_FOLDER": str(Path(tmp) / "out"),
            "TRACKERS_TO_EVAL": list(results),
            "BENCHMARK": benchmark,
            "SPLIT_TO_EVAL": "train",
            "SKIP_SPLIT_FOL": True,
            "SEQ_INFO": dict(seq_lengths),
            "PRINT_CONFIG": False,
            "DO_PREPROC": benchmark != "MOT15",
        })
        return _scores(_run(te, dataset))


def seq_length(folder: Path) -> int:
    """Sequence length from ``seqinfo.ini``."""
    from .sources.motchallenge import read_seqinfo

    info = read_seqinfo(folder)
    if info is None:
        raise EvaluationError(f"{folder / 'seqinfo.ini'}: not found")
    return info.length


def benchmark_kind(source: Source) -> str:
    """How TrackEval must read a source's ground truth: MOT15 (10 columns), MOT17 (9), KITTI; ``none`` without."""
    from .sources.kitti import KittiSequence
    from .sources.motchallenge import MOTSequence, gt_layout

    if isinstance(source, KittiSequence):
        return "KITTI"
    if isinstance(source, MOTSequence):
        return gt_layout(source.folder / "gt" / "gt.txt") or "none"
    return "none"


def score_sequences(kind: str, folders: dict[str, Path], lens: dict[str, int], per_variant: dict[str, dict[str, Path]]) -> dict:
    """TrackEval's scores of some variants' results files on some sequences of one benchmark."""
    if kind == "KITTI":
        roots = {folders[s] for s in lens}
        if len(roots) != 1:
            raise UserError(f"KITTI sequences from several roots cannot be combined: {', '.join(map(str, sorted(roots)))}")
        return evaluate_kitti(roots.pop(), lens, per_variant)
    with _one_root({s: folders[s] for s in lens}) as root:
        return evaluate(root, lens, per_variant, benchmark=kind)


@contextlib.contextmanager
def _one_root(folders: dict[str, Path]) -> Iterator[Path]:
    """A folder holding every sequence of a group by name (TrackEval reads one ground-truth root)."""
    parents = {f.parent for f in folders.values()}
    if len(parents) == 1 and all(f.name == s for s, f in folders.items()):
        yield parents.pop()
        return
    with tempfile.TemporaryDirectory(prefix="sort3d-gt-") as tmp:
        for seq, folder in folders.items():
            (Path(tmp) / seq).symlink_to(folder.resolve(), target_is_directory=True)
        yield Path(tmp)
