"""``sort2d``'s step fused into a few array operations: the decisions and the record of the shared loop, faster.

SORT's model is four filters per track that never touch: ``(u, du)``, ``(v, dv)``, ``(s, ds)`` (a
position and its velocity) and ``r`` alone. Its F, Q, R and P0 couple nothing else, so every covariance
stays block-diagonal and the Kalman arithmetic is elementwise on ``(N, 4)`` arrays: no matrix
products, no inverses. At MOT15's six boxes a frame the time goes to Python calls, not arithmetic, so
the step is a few compiled kernels (``sort_kernels``) and the numpy calls of births and deletions. The shared loop (``Tracker`` with ``Sort2DModel``) stays the reference: tests compare the
two record for record.
"""

from __future__ import annotations

import numpy as np

from .boxes import IMAGE_BOX
from . import costs, sort_kernels as kernels
from .sort_assignment_kernels import sort_assignment
from .lifecycle import Counters
from .record import Death, StepRecord, stage_record
from .association import Predicted, iou_box_stage
from .sort2d import Sort2DModel
from .tracker import Tracker, loop_record
from .view import View

# One column of floats per track (contiguous rows are the cheap ones to work on): state
# [u, v, s, r, du, dv, ds, 0] (r has no velocity: a zero row), then the covariance blocks per
# measured component: position variance, position-velocity, velocity variance.
_X, _V, _PP, _PV, _VV, _HEIGHT = slice(0, 4), slice(4, 8), slice(8, 12), slice(12, 16), slice(16, 20), kernels.HEIGHT
# One column of integers per track: id, age, hits, hit streak, frames since the last update.
_ID, _AGE, _HITS, _STREAK, _SINCE = range(5)
_BOX_COLUMNS = IMAGE_BOX  #: the image box in a descriptor row (or rows of descriptor boxes)


def _block_structure(model: Sort2DModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SORT's noise as columns of the track layout: Q, R (per measured component) and a new track's
    column (P0), after checking that its matrices really are four uncoupled blocks with dt = 1."""
    mo = model.motion
    coupled = np.eye(7)
    coupled[[0, 1, 2], [4, 5, 6]] = 1.0
    if (mo.dim_x, mo.dim_z) != (7, 4) or not np.array_equal(mo.H, np.eye(4, 7)) or not np.array_equal(mo.F, coupled):
        raise ValueError("the fused SORT step needs SORT's 7-state constant-velocity model (dt = 1) measuring [u, v, s, r]")
    for name, a in (("Q", mo.Q), ("R", mo.R), ("P0", mo.P0)):
        if np.any(a - np.diag(np.diag(a))):
            raise ValueError(f"the fused SORT step needs a diagonal {name}")
    columns = []
    for d in (np.diag(mo.Q), np.diag(mo.P0)):
        col = np.zeros((_HEIGHT, 1))
        col[_PP, 0], col[_VV, 0] = d[:4], np.append(d[4:7], 0.0)
        columns.append(col)
    return columns[0], np.diag(mo.R)[:, None].copy(), columns[1]


def _columns(a: np.ndarray, which: np.ndarray) -> np.ndarray:
    """The columns ``which`` of ``a``, C-contiguous: numpy gives such a selection in Fortran order, and each
    kernel would compile a second time for it (0.9 s on a first run)."""
    return np.ascontiguousarray(a[:, which])


class FusedSortTracker(Tracker):
    """``sort2d`` with its step fused (see the module docstring); the same ``StepRecord`` as ``Tracker(Sort2DModel())``.

    The filter is not swappable here: a tracker given another ``kalman_filter`` runs the shared loop.
    Only SORT's counters are kept (ids, age, hits, hit streak, frames since the last update,
    confirmation); ``x``, ``P`` and ``counters`` are built from them when asked.
    """

    compiled_input_check = True  #: its whole step is about 0.1 ms: the kernel's 6 microseconds count here

    def __init__(self, model: Sort2DModel, name: str = "") -> None:
        self._q, self._r, self._born = _block_structure(model)
        super().__init__(model, name=name)

    def _clear(self) -> None:
        super()._clear()
        self._cols = np.empty((_HEIGHT, 0))  #: floats per track (the layout above)
        self._ints = np.empty((5, 0), np.int64)  #: id, age, hits, hit streak, frames since the last update
        self._flags = np.empty((2, 0), bool)  #: confirmed, reported at least once
        self._dets = np.empty((0, 7))  #: each track's last matched detection

    # The shared loop's attributes, read from the fused columns (its ``_clear`` assigns empty ones).
    @property
    def x(self) -> np.ndarray:  # type: ignore[override]
        """Track states ``(N, 7)`` ``[u, v, s, r, du, dv, ds]``."""
        return self._cols[:7].T.copy()

    @x.setter
    def x(self, value: np.ndarray) -> None:
        if len(value):
            raise AttributeError("the fused SORT tracker's state is set by step() only")

    @property
    def P(self) -> np.ndarray:  # type: ignore[override]
        """Track covariances ``(N, 7, 7)``, from the blocks."""
        return kernels.covariances(self._cols)

    @P.setter
    def P(self, value: np.ndarray) -> None:
        if len(value):
            raise AttributeError("the fused SORT tracker's covariances are set by step() only")

    @property
    def counters(self) -> Counters:  # type: ignore[override]
        """The lifecycle counters as the shared loop keeps them (a copy)."""
        c = Counters()
        if hasattr(self, "_ints"):
            c.add(self._ints[_ID].copy())
            c.age, c.hits, c.hit_streak, c.time_since_update = (self._ints[i].copy() for i in (_AGE, _HITS, _STREAK, _SINCE))
            c.confirmed, c.reported_once = self._flags[0].copy(), self._flags[1].copy()
        return c

    @counters.setter
    def counters(self, value: Counters) -> None:
        if len(value):
            raise AttributeError("the fused SORT tracker's counters are set by step() only")

    @property
    def ids(self) -> np.ndarray:
        return self._ints[_ID].copy()

    def step(self, dets: np.ndarray, frame: int | None = None, view: View | None = None) -> StepRecord:
        """Advance one frame with ``dets`` (M, 7) descriptors; SORT needs no ``view``."""
        frame = self.frame_count + 1 if frame is None else frame
        dets = self._validate(dets, frame)  # before anything changes: a refused frame leaves the tracker as it was
        self.frame_count += 1
        model, life = self.model, self.model.lifecycle
        T, I, B, D = self._cols, self._ints, self._flags, self._dets
        deaths: list[Death] = []

        if T.shape[1]:  # predict: x' = F x, P' = F P F^T + Q block by block, in filterpy's order of sums
            kernels.predict(T, self._q)  # in place; a shrinking box's area never goes negative (SORT)
            kernels.age(I)
        pred_boxes, finite = kernels.predicted_boxes(T)
        if not finite:
            valid = np.isfinite(pred_boxes[:, _BOX_COLUMNS]).all(axis=1)
            deaths += [Death(int(I[_ID, i]), "invalid_prediction", int(I[_AGE, i]), int(I[_HITS, i])) for i in np.nonzero(~valid)[0]]
            T, I, B, D, pred_boxes = _columns(T, valid), _columns(I, valid), _columns(B, valid), D[valid], pred_boxes[valid]
        pred_ids = I[_ID].copy()
        pred_means = T[:7].T.copy()
        pred_covs = kernels.covariances(T)

        # Associate: SORT's IoU stage, dense at these sizes (the shared stage, sparse, for crowds).
        n, m = len(pred_ids), len(dets)
        threshold = model.config.iou_threshold
        if n * m <= costs.SPARSE_PAIRS or threshold <= 0:
            iou = kernels.iou_boxes(pred_boxes, dets)
            a = sort_assignment(iou, threshold)
            rows, cols, born = a.track_rows, a.det_cols, a.unmatched_dets
            stage = stage_record("iou", "1 - IoU", f"IoU >= {threshold:g}", pred_ids, np.arange(m), 1.0 - iou, iou >= threshold, rows, cols)
            matched_costs = stage.matched_costs
        else:
            pred = Predicted(pred_ids, pred_means, pred_covs, pred_boxes, I[_SINCE].copy(), B[0].copy(), D[:, :6].copy())
            assoc = iou_box_stage(pred, dets, threshold, volume=False)
            rows, cols, born, stage, matched_costs = assoc.track_rows, assoc.det_cols, assoc.unmatched_dets, assoc.stages[0], assoc.costs

        # Update the matched tracks: each block's Kalman update, elementwise.
        k = len(born)
        if len(rows) or k:
            z = kernels.measurements(dets)  # SORT's convert_bbox_to_z
        if len(rows):  # the filter, the counters (hits, hit streak, frames since) and the last detections
            kernels.matched(T, I, D, rows, z, cols, self._r, dets)
        is_missed = np.ones(n, bool)
        is_missed[rows] = False

        # Births, in SORT's order of unmatched detections.
        new_ids = np.arange(self._next_id, self._next_id + k, dtype=np.int64)
        self._next_id += k
        if k:
            new = np.repeat(self._born, k, axis=1)
            new[_X] = z[:, born]
            T = np.concatenate([T, new], axis=1)
            new_ints = np.zeros((5, k), np.int64)
            new_ints[_ID] = new_ids
            I = np.concatenate([I, new_ints], axis=1)
            B = np.concatenate([B, np.zeros((2, k), bool)], axis=1)
            D = np.concatenate([D, dets[born]])

        # Report (SORT's rule), then delete what has expired.
        order, confirmations, gone = kernels.report(I, B, self.frame_count > life.min_hits, life.min_hits, life.max_age)
        out_ids = I[_ID, order]
        out_boxes = kernels.boxes(T, order)
        out_scores = D[order, 6]
        n_tracks = I.shape[1]  # rows before deletions, births last
        if gone.any():
            for mask, reason in ((gone & B[0], "max_age"), (gone & ~B[0], "tentative_miss")):
                deaths += [Death(int(I[_ID, i]), reason, int(I[_AGE, i]), int(I[_HITS, i])) for i in mask.nonzero()[0]]
            keep = ~gone
            T, I, B, D = _columns(T, keep), _columns(I, keep), _columns(B, keep), D[keep]
        self._cols, self._ints, self._flags, self._dets = T, I, B, D

        return loop_record(
            frame=frame, state_names=model.motion.state_names, position_axes=self._position_axes,
            pred_ids=pred_ids, pred_means=pred_means, pred_covs=pred_covs, pred_boxes=pred_boxes,
            stages=(stage,), rows=rows, cols=cols, matched_costs=matched_costs, matched_stage=np.zeros(len(rows), np.int64),
            n_dets=m, is_missed=is_missed, new_ids=new_ids, born=born, confirmations=confirmations, deaths=deaths,
            n_tracks=n_tracks, order=order, out_ids=out_ids, out_boxes=out_boxes, out_scores=out_scores, alive_ids=I[_ID].copy(),
        )
