"""A run's own TrackEval scores (HOTA, MOTA, IDF1) for its end-of-run table, when the source has ground truth.

Each lane's rows are the ones its results file gets (``--results``, or a file of its own in a
temporary folder), scored by TrackEval as ``eval`` and ``bench`` score them; a synthetic scene's
ground truth, which comes with its frames, is gathered as the run passes and written as a
MOTChallenge ``gt/gt.txt`` first.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tracker import StepRecord

from .evaluation import EvaluationError, benchmark_kind, score_sequences
from .sink import Sink
from .sources.frames import NOTHING, Frame, Source
from .sources.motchallenge import write_seqinfo

#: the scores a run's table shows
RUN_SCORES = ("HOTA", "MOTA", "IDF1")


@dataclass
class TruthRows(Sink):
    """A sink gathering the ground truth that comes with each frame, as MOTChallenge ``gt.txt`` rows."""

    needs = NOTHING  # the truth comes with every frame

    lines: list[str] = field(default_factory=list)

    def on_frame(self, frame: Frame, descriptors: np.ndarray, record: StepRecord) -> None:
        t = frame.truth
        if t is None:
            return
        for i, b, v in zip(t.ids.tolist(), t.boxes.tolist(), t.visibility.tolist()):
            self.lines.append(f"{frame.index},{int(i)},{b[0]:.2f},{b[1]:.2f},{b[2] - b[0]:.2f},{b[3] - b[1]:.2f},1,1,{v:.3f}")

    def close(self, outcome: str = "done") -> None:
        """Nothing to release: the rows are written when the run is scored."""


class RunScoring:
    """Where a run's lanes leave rows to be scored, and their scores once it is complete."""

    def __init__(self, source: Source, kind: str, truth: TruthRows | None) -> None:
        self.source, self.kind, self.truth = source, kind, truth
        self._workdir: Path | None = None
        self.seq = str(getattr(source, "seq", None) or (source.folder.name if hasattr(source, "folder") else source.info.name))

    @classmethod
    def for_source(cls, source: Source) -> RunScoring | None:
        """Scoring for a source with ground truth TrackEval can read (a sequence's ``gt/``, KITTI labels, a synthetic scene's)."""
        if not source.offers.truth:
            return None
        kind = benchmark_kind(source)
        if kind != "none":
            return cls(source, kind, None)
        if source.info.name.startswith("synthetic-"):
            return cls(source, "MOT17", TruthRows())
        return None

    @property
    def workdir(self) -> Path:
        """A temporary folder of the scoring's own, made when first needed: a run whose rows all go to the user's
        files, scored against a sequence's own ``gt/``, makes none (and a run killed outright leaves none behind)."""
        if self._workdir is None:
            self._workdir = Path(tempfile.mkdtemp(prefix="sort3d-score-"))
        return self._workdir

    def results_path(self, lane: str) -> Path:
        """A results file for a lane the user asked no ``--results`` of."""
        return self.workdir / "results" / f"{lane.replace('/', '-')}.txt"

    def scores(self, results: dict[str, Path]) -> dict[str, dict[str, float]]:
        """TrackEval's scores of each lane's results file (lane -> metric); raises EvaluationError when it cannot."""
        folder = self._ground_truth()
        lens = {self.seq: self.source.info.length}
        try:
            raw = score_sequences(self.kind, {self.seq: folder}, lens, {lane: {self.seq: p} for lane, p in results.items()})
        except EvaluationError:
            raise
        except Exception as exc:  # noqa: BLE001  (TrackEval's own complaints: the run's table says so in a line)
            raise EvaluationError(f"{type(exc).__name__}: {exc}") from None
        return {lane: per_seq[self.seq] for lane, per_seq in raw.items()}

    def _ground_truth(self) -> Path:
        if self.truth is None:
            return Path(self.source.root if self.kind == "KITTI" else self.source.folder)  # type: ignore[attr-defined]
        folder = self.workdir / "gt" / self.seq
        (folder / "gt").mkdir(parents=True, exist_ok=True)
        write_seqinfo(folder, self.source.info)
        (folder / "gt" / "gt.txt").write_text("\n".join(self.truth.lines) + "\n")
        return folder

    def cleanup(self) -> None:
        if self._workdir is not None:
            shutil.rmtree(self._workdir, ignore_errors=True)
