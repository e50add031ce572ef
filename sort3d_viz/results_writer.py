"""Results files as trackers' results are shared: MOTChallenge or KITTI rows, written as frames arrive."""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tracker.boxes import IMAGE_BOX
from tracker import StepRecord

from .camera import PinholeCamera
from .interpolation import interpolate_rows, unreported_matches
from .outputs import OutputError, StagedFile
from .sink import Sink
from .sources.frames import NOTHING, Frame
from .sources.kitti import kitti_result_rows
from .sources.results import result_rows


@dataclass
class ResultsWriter(Sink):
    """Result rows, one file per run, written as frames arrive: MOTChallenge (``mot``) or KITTI (``kitti``).

    Rows go to a file of their own beside ``path``, renamed over it when the run completes (see
    ``outputs.StagedFile``), so a failed run never leaves a half-written results file at ``path``.
    """

    needs = NOTHING  # rows come from the record alone

    path: Path
    fmt: str = "mot"
    camera: PinholeCamera | None = None  #: with KITTI rows: back-project each track's feet into 3D
    #: ``run --interpolate``: once the run is complete, give each reported track the frames it was matched in
    #: unreported and fill its gaps of at most ``max_gap`` frames (``interpolation.interpolate_rows``; MOTChallenge rows only)
    interpolate: str | None = None
    max_gap: int = 0

    def __post_init__(self) -> None:
        if self.interpolate and self.fmt != "mot":
            raise OutputError(f"{self.path}: --interpolate fills MOTChallenge results; KITTI rows are written as tracked")
        self.staged = StagedFile(Path(self.path))  # raises OutputError when it cannot be written
        # Unbuffered, one write per frame: a run killed at any moment leaves whole rows only.
        self._fh = open(self.staged.temp, "wb", buffering=0)
        self._size = 0
        self.write_error: str | None = None
        self._held: list[np.ndarray] = []  #: with ``interpolate``: the matches each frame did not report

    def _write(self, text: str) -> None:
        data = text.encode("utf-8")
        try:
            written = self._fh.write(data)
            if written != len(data):  # the disk filled mid-frame: take the half frame back
                raise OSError(28, "No space left on device")
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fh.fileno(), self._size)
            self.write_error = exc.strerror or str(exc)
            raise OutputError(f"{self.path}: cannot be written ({self.write_error})") from None
        self._size += len(data)

    def on_frame(self, frame: Frame, descriptors: np.ndarray, record: StepRecord) -> None:
        boxes = record.output_boxes[:, IMAGE_BOX]
        if self.fmt == "kitti":
            rows = kitti_result_rows(frame.index, record.output_ids, boxes, record.output_scores, self._feet(descriptors, record))
        else:
            rows = result_rows(frame.index, record.output_ids, boxes, record.output_scores)
        if rows:
            self._write("\n".join(rows) + "\n")
        if self.interpolate:
            self._held.append(unreported_matches(record, descriptors))

    def _feet(self, desc: np.ndarray, record: StepRecord) -> np.ndarray | None:
        """Bottom-centre of each reported box in camera metres: the track's own position where the
        tracker located it in metres, else the box's bottom at the track's (or its detection's) depth."""
        if self.camera is None:
            return None
        b = record.output_boxes
        z = (b[:, 2] + b[:, 5]) / 2.0
        det = record.output_det_indices if len(record.output_det_indices) == len(b) else np.full(len(b), -1)
        borrow = ~np.isfinite(z) & (det >= 0)
        z[borrow] = (desc[det[borrow], 2] + desc[det[borrow], 5]) / 2.0
        feet = self.camera.backproject((b[:, 0] + b[:, 3]) / 2.0, b[:, 4], z)
        if record.output_points is not None:
            own = np.isfinite(record.output_points).all(axis=1)
            p = record.output_points[own]
            # x and depth from the track; the bottom of the box at that depth for the height
            feet[own] = np.column_stack([p[:, 0], (b[own, 4] - self.camera.cy) * p[:, 2] / self.camera.fy, p[:, 2]])
        return feet

    def finish(self) -> None:
        """The run is complete: with ``interpolate``, the rows written are read back with the gaps filled."""
        if not self.interpolate or self._size == 0:
            return
        self._fh.flush()
        rows = np.loadtxt(self.staged.temp, delimiter=",", ndmin=2)
        rows, _ = interpolate_rows(rows, self.max_gap, self.interpolate, np.concatenate(self._held))  # type: ignore[arg-type]
        lines = [f"{int(r[0])},{int(r[1])},{r[2]:.2f},{r[3]:.2f},{r[4]:.2f},{r[5]:.2f},{r[6]:.3f},-1,-1,-1" for r in rows.tolist()]
        os.ftruncate(self._fh.fileno(), 0)
        os.lseek(self._fh.fileno(), 0, os.SEEK_SET)
        self._size = 0
        self._write("\n".join(lines) + "\n")

    def close(self, outcome: str = "done") -> None:
        if not self._fh.closed:
            with contextlib.suppress(OSError):
                self._fh.close()
            self.staged.finish("failed" if self.write_error is not None else outcome)
