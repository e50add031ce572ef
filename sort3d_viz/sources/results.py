"""Another tracker's results read back: MOTChallenge rows (``frame,id,x,y,w,h,score,...``) or KITTI rows.

One reader serves both ``eval`` (which checks a file before TrackEval sees it) and the results lane
(``sort3d_viz.replay``), so a file either lane or scorer accepts is read the same way. Every
problem is a ``ResultsError`` naming the file and line. The rows are written here too (``result_rows``),
with the rounding ``as_written`` mirrors, so what a run writes and what is read back are one format.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SequenceError
from .frames import FrameRows
from .text import MAX_COORDINATE, check_readable_file

#: how a bad row is described, per format
_ROW = {
    "mot": "MOTChallenge row (frame,id,x,y,w,h,score,...)",
    "kitti": "KITTI tracking row (frame id type truncated occluded alpha x1 y1 x2 y2 h w l x y z ry)",
}


def as_written(boxes: np.ndarray) -> np.ndarray:
    """``[x1, y1, x2, y2]`` boxes as a results file gives them back: x, y, w, h rounded to 2 decimals."""
    b = np.asarray(boxes, float).reshape(-1, 4)
    cols = (b[:, 0], b[:, 1], b[:, 2] - b[:, 0], b[:, 3] - b[:, 1])
    x, y, w, h = (np.array([float(f"{v:.2f}") for v in c.tolist()]) for c in cols)  # the file's own rounding
    return np.column_stack([x, y, x + w, y + h]).reshape(-1, 4)


def result_rows(frame: int, ids: np.ndarray, boxes: np.ndarray, scores: np.ndarray | None = None) -> list[str]:
    """MOTChallenge result lines for one frame's ``[x1, y1, x2, y2]`` boxes."""
    # as Python numbers: formatting numpy scalars one by one cost a tenth of a ms a frame at MOT17-04's density
    confs = [1.0] * len(ids) if scores is None else np.asarray(scores, float).tolist()
    return [f"{frame},{int(i)},{x1:.2f},{y1:.2f},{x2 - x1:.2f},{y2 - y1:.2f},{conf:.3f},-1,-1,-1"
            for i, (x1, y1, x2, y2, *_), conf in zip(np.asarray(ids).tolist(), np.asarray(boxes, float).tolist(), confs)]


class ResultsError(SequenceError):
    """A results file that cannot be read as the format says (the message names file and line)."""


class TrackResults:
    """Every reported box of a results file, by frame: ids, boxes ``[x1, y1, x2, y2]`` exactly as written, scores."""

    def __init__(self, path: Path, table: np.ndarray) -> None:
        self.path = Path(path)
        self._table = FrameRows(table.reshape(-1, 7))  #: ``[frame, id, x1, y1, x2, y2, score]`` rows
        self.ids = self._table.sorted[:, 1].astype(np.int64)  #: (R,) every row's id, in frame order

    def frame(self, frame: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One frame's ids, boxes and scores (1 where the file gives none)."""
        rows = self._table.rows(frame)
        return rows[:, 1].astype(np.int64), rows[:, 2:6], rows[:, 6]

    def spans(self) -> dict[int, tuple[int, int]]:
        """Each id's first and last frame."""
        out: dict[int, tuple[int, int]] = {}
        for f, i in zip(self._table.sorted[:, 0].astype(np.int64).tolist(), self.ids.tolist()):
            first, _ = out.get(i, (f, f))
            out[i] = (min(first, f), f)
        return out


def read_results(path: Path, length: int, fmt: str = "mot", first_frame: int | None = None) -> TrackResults:
    """Read and check a results file of a sequence of ``length`` frames.

    MOTChallenge frames run 1..length, KITTI frames 0..length-1 (``first_frame`` overrides); ids are
    whole numbers and appear once per frame (KITTI's DontCare rows, id -1, and its other classes are
    skipped). Raises ResultsError at the first row TrackEval would choke on.
    """
    path = Path(path)
    kitti = fmt == "kitti"
    if not path.exists():
        raise ResultsError(f"{path}: results file not found")
    try:
        check_readable_file(path)
    except SequenceError as exc:
        raise ResultsError(str(exc)) from None
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ResultsError(f"{path}: not a readable text file ({getattr(exc, 'strerror', None) or exc})") from None
    first = (0 if kitti else 1) if first_frame is None else first_frame
    fields = 17 if kitti else 6
    seen: set[tuple[int, int]] = set()
    frames, ids, boxes, scores = [], [], [], []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        parts = line.split() if kitti else line.split(",")
        numbers = [parts[0], parts[1], *parts[3:]] if kitti else parts
        try:
            values = [float(x) for x in numbers]
        except ValueError:
            values = []
        where = f"{path}:{number}"
        if len(parts) < fields or not values or not all(np.isfinite(values)):
            raise ResultsError(f"{where}: not a {_ROW[fmt]}: {line.strip()[:60]!r}")
        frame, track = values[0], values[1]
        if frame != int(frame) or track != int(track):
            raise ResultsError(f"{where}: frame and id must be whole numbers: {line.strip()[:60]!r}")
        if not first <= frame < first + length:
            raise ResultsError(f"{where}: frame {int(frame)} is outside the sequence ({first}..{first + length - 1})")
        if track >= 0 and (int(frame), int(track)) in seen:
            raise ResultsError(f"{where}: id {int(track)} appears twice in frame {int(frame)}")
        seen.add((int(frame), int(track)))
        if kitti:
            if parts[2] != "Pedestrian" or track < 0:
                continue
            box, score = values[5:9], values[16] if len(values) > 16 else 1.0
        else:
            x, y, w, h = values[2:6]
            box, score = [x, y, x + w, y + h], values[6] if len(values) > 6 else 1.0
        if max(abs(v) for v in box) > MAX_COORDINATE:
            raise ResultsError(f"{where}: a box beyond {MAX_COORDINATE:g} pixels: {line.strip()[:60]!r}")
        frames.append(int(frame))
        ids.append(int(track))
        boxes.append(box)
        scores.append(score)
    table = np.column_stack([frames, ids, np.asarray(boxes, float).reshape(-1, 4), scores]) if frames else np.empty((0, 7))
    return TrackResults(path, table)
