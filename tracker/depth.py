"""``depth``: the default tracker — SORT with metric depth as a first-class, honestly-noised state.

Why it beats the seed's variants: pixels and metres are never added together. The image part
``[u, v, a, h]`` (centre, aspect, height) uses DeepSORT's height-proportional noise; depth ``d``
(metres) gets its own noise model, proportional to depth as every depth source's error is, plus
the depth spread seen inside the box (a partly hidden person's box mixes in the occluder).
A detection's depth is read at the far end of its robust range, since what hides a person
stands in front of them. Association runs in stages:

1. ``iou+depth`` — cost ``1 - IoU * exp(-q/2)`` where ``q`` is the normalised squared depth
   difference (a 1-dof chi-square); pairs need IoU above a threshold *and* ``q`` inside the
   chi-square gate, so a person passing in front of another cannot steal the other's track.
   Tracks matched in the previous frame choose first, then the coasting ones (DeepSORT's cascade).
2. ``mahalanobis`` — confirmed tracks that found nothing (typically coasting through an
   occlusion, their predicted box drifted off) compete for the leftover confident detections by
   Mahalanobis distance over the image measurement plus the depth term, chi-square gated.

Confirmed tracks survive ``max_age`` missed frames, so an occluded person keeps their id.
With ``use_depth=False`` it is its own 2D twin: same motion in the image, same lifecycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from . import costs, kalman
from .assignment import gated_assignment
from .lifecycle import LifecycleConfig
from .motion import constant_velocity
from .record import StageRecord
from .sort2d import with_depth
from .tracker import Association, Predicted


@dataclass(frozen=True)
class DepthConfig:
    """Parameters of the depth-aware tracker; defaults tuned on the synthetic scenes."""

    use_depth: bool = True  #: False gives the 2D twin (the ablation of what depth adds)
    #: tracks matched last frame choose first (DeepSORT's cascade), so a coasting track cannot
    #: take the detection of a person who is still in view
    prioritise_recent: bool = True
    #: confirmed tracks (recent, then coasting, then by Mahalanobis) before tentative ones
    confirmed_first: bool = True
    iou_threshold: float = 0.2  #: stage 1 rejects pairs with image IoU below this
    depth_gate_confidence: float = 0.99  #: chi-square (1 dof) confidence of the depth gate
    mahalanobis_gate_confidence: float = 0.90  #: chi-square confidence of the stage 2 gate
    #: only detections this confident may re-acquire a coasting track in the Mahalanobis stage
    #: (ByteTrack's high-score threshold): a stray low-score box must not capture a lost identity
    recovery_min_score: float = 0.6
    max_age: int = 15  #: frames a confirmed track may miss in the open before deletion
    #: frames a confirmed track may coast while a nearer matched track covers it (depth order
    #: tells who hides whom); the 2D twin has no depth order and uses ``max_age`` only
    max_age_occluded: int = 30
    min_hits: int = 3  #: frames a track must be detected in (birth included) to be confirmed
    std_position: float = 1.0 / 20.0  #: position noise as a fraction of box height
    std_velocity: float = 1.0 / 160.0  #: velocity noise as a fraction of box height
    depth_noise_relative: float = 0.05  #: depth measurement std as a fraction of depth
    depth_noise_absolute: float = 0.10  #: depth measurement std floor, metres
    depth_process_std: float = 0.05  #: depth random walk per frame, metres
    depth_velocity_std: float = 0.02  #: depth velocity random walk per frame, metres/frame
    #: where in a detection's depth range [z_min, z_max] the person is taken to be: 0.5 is the
    #: centre; towards 1 favours the far side, since what hides part of a person stands in front
    depth_reference: float = 1.0
    #: how much the depth spread inside a box (occluder and person mixed) adds to its depth variance
    depth_spread_weight: float = 1.0


class DepthModel:
    """Track model of the depth-aware tracker (see module docstring)."""

    def __init__(self, config: DepthConfig = DepthConfig()) -> None:
        self.config = config
        self.uses_depth = config.use_depth
        measured = ["u", "v", "a", "h"] + (["d"] if config.use_depth else [])
        self.position_names = ("u", "v", "d") if config.use_depth else ("u", "v")
        ones = {name: 1.0 for name in measured + ["v" + m for m in measured]}
        # Noise here is per track (it scales with box height and depth); the builder's
        # unit matrices only fix the structure.
        self.motion = constant_velocity(measured, measured, measurement_var=ones, process_var=ones, initial_var=ones)
        self.lifecycle = LifecycleConfig(
            max_age=config.max_age, min_hits=config.min_hits, report_rule="confirmed", max_age_tentative=0,
            max_age_occluded=config.max_age_occluded if config.use_depth else None,
        )
        self.dim_z = len(measured)
        self.depth_gate = float(chi2.ppf(config.depth_gate_confidence, 1))
        self.mahalanobis_gate = float(chi2.ppf(config.mahalanobis_gate_confidence, self.dim_z))

    # -- noise -----------------------------------------------------------------------------
    def _depth_std(self, d: np.ndarray) -> np.ndarray:
        return self.config.depth_noise_relative * np.abs(d) + self.config.depth_noise_absolute

    def _det_depth(self, dets: np.ndarray) -> np.ndarray:
        """Depth of a detection from its descriptor range (see ``DepthConfig.depth_reference``)."""
        w = self.config.depth_reference
        return (1.0 - w) * dets[:, 2] + w * dets[:, 5]

    def _det_depth_var(self, dets: np.ndarray) -> np.ndarray:
        """Depth variance of detections: the source's noise plus the spread seen inside the box.

        A partly occluded person's box mixes their depth with the occluder's; the wide range
        that results makes that depth count for little instead of dragging the track forward.
        """
        d = self._det_depth(dets)
        spread = (dets[:, 5] - dets[:, 2]) / 2.0
        return self._depth_std(d) ** 2 + self.config.depth_spread_weight * spread**2

    def _diag(self, stds: list[np.ndarray]) -> np.ndarray:
        s = np.stack(stds, axis=1) ** 2
        out = np.zeros(s.shape + (s.shape[1],))
        idx = np.arange(s.shape[1])
        out[:, idx, idx] = s
        return out

    def measurement_noise(self, x: np.ndarray, dets: np.ndarray | None = None) -> np.ndarray:
        """Per-track R; with ``dets`` the depth part is each detection's own (spread-aware) variance."""
        c, h = self.config, x[:, 3]
        p = c.std_position * h
        stds = [p, p, np.full_like(h, 1e-1), p]
        if c.use_depth:
            stds.append(self._depth_std(x[:, 4]) if dets is None else np.sqrt(self._det_depth_var(dets)))
        return self._diag(stds)

    def process_noise(self, x: np.ndarray) -> np.ndarray:
        c, h = self.config, x[:, 3]
        p, v = c.std_position * h, c.std_velocity * h
        pos = [p, p, np.full_like(h, 1e-2), p]
        vel = [v, v, np.full_like(h, 1e-5), v]
        if c.use_depth:
            pos.append(np.full_like(h, c.depth_process_std))
            vel.append(np.full_like(h, c.depth_velocity_std))
        return self._diag(pos + vel)

    def initiate(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, h = self.config, z[:, 3]
        x0 = np.zeros((len(z), self.motion.dim_x))
        x0[:, : self.dim_z] = z
        p, v = 2 * c.std_position * h, 10 * c.std_velocity * h
        pos = [p, p, np.full_like(h, 1e-2), p]
        vel = [v, v, np.full_like(h, 1e-5), v]
        if c.use_depth:
            pos.append(2 * self._depth_std(z[:, 4]))
            vel.append(np.full_like(h, 10 * c.depth_velocity_std))
        return x0, self._diag(pos + vel)

    # -- geometry --------------------------------------------------------------------------
    def measure(self, dets: np.ndarray) -> np.ndarray:
        w = dets[:, 3] - dets[:, 0]
        h = dets[:, 4] - dets[:, 1]
        cols = [(dets[:, 0] + dets[:, 3]) / 2.0, (dets[:, 1] + dets[:, 4]) / 2.0, w / h, h]
        if self.config.use_depth:
            cols.append(self._det_depth(dets))
        return np.stack(cols, axis=1) if len(dets) else np.empty((0, self.dim_z))

    def before_predict(self, x: np.ndarray) -> np.ndarray:
        """Stop a shrinking box from reaching a non-positive height."""
        x = x.copy()
        vh = self.dim_z + 3
        x[x[:, 3] + x[:, vh] <= 1.0, vh] = 0.0
        return x

    def boxes(self, x: np.ndarray, last_dets: np.ndarray) -> np.ndarray:
        w = x[:, 2] * x[:, 3]
        b = np.stack([x[:, 0] - w / 2, x[:, 1] - x[:, 3] / 2, x[:, 0] + w / 2, x[:, 1] + x[:, 3] / 2], axis=1)
        if not self.config.use_depth:
            nan = np.full(len(x), np.nan)
            return with_depth(b, nan, nan)
        half = (last_dets[:, 5] - last_dets[:, 2]) / 2.0
        half = np.where(np.isfinite(half), half, 0.25)
        return with_depth(b, x[:, 4] - half, x[:, 4] + half)

    def occluded(self, x: np.ndarray, last_dets: np.ndarray, matched: np.ndarray, missed: np.ndarray) -> np.ndarray:
        """Which missed tracks are hidden: half their predicted box covered by a matched track nearer by 0.5 m."""
        if not self.config.use_depth or len(matched) == 0:
            return np.zeros(len(missed), bool)
        boxes = self.boxes(x, last_dets)
        a, b = boxes[missed][:, [0, 1, 3, 4]], boxes[matched][:, [0, 1, 3, 4]]
        w = np.maximum(0, np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]))
        h = np.maximum(0, np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]))
        cover = w * h / np.maximum((a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1]), 1e-9)[:, None]
        nearer = x[matched, 4][None, :] < x[missed, 4][:, None] - 0.5
        return ((cover >= 0.5) & nearer).any(axis=1)

    # -- association -----------------------------------------------------------------------
    def _stage(self, name: str, label: str, gate: str, pred: Predicted, rows: np.ndarray, cols: np.ndarray,
               cost: np.ndarray, allowed: np.ndarray) -> tuple[StageRecord, np.ndarray, np.ndarray]:
        """Assign ``rows`` (tracks) to ``cols`` (detections) on the given sub-matrices; returns the record and pairs."""
        a = gated_assignment(cost, allowed)
        record = StageRecord(name, label, pred.ids[rows], cols, cost, allowed, gate,
                             pred.ids[rows[a.track_rows]], cols[a.det_cols], cost[a.track_rows, a.det_cols])
        return record, rows[a.track_rows], cols[a.det_cols]

    def _overlap_costs(self, pred: Predicted, dets: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cost ``1 - IoU [* exp(-q/2)]`` and gate of every track/detection pair, ``(N, M)`` each.

        Pairs whose boxes do not overlap along x have IoU 0, so cost 1 and outside the gate; with
        many boxes only the overlapping pairs are scored (the same matrices as scoring them all).
        """
        c = self.config
        tracks, boxes = pred.boxes[:, [0, 1, 3, 4]], dets[:, [0, 1, 3, 4]]
        shape = (len(tracks), len(boxes))
        dense = shape[0] * shape[1] <= costs.SPARSE_PAIRS or c.iou_threshold <= 0
        # Every pair (index arrays that broadcast to N x M) or only the candidates (flat).
        rows, cols = (np.arange(shape[0])[:, None], np.arange(shape[1])[None, :]) if dense else costs.iou_2d_candidates(tracks, boxes)
        sim = costs.iou_2d_pairs(tracks[rows], boxes[cols])
        ok = sim >= c.iou_threshold
        if c.use_depth:
            q = costs.depth_consistency(pred.x[:, 4], pred.P[:, 4, 4], z[:, 4], self._det_depth_var(dets), rows, cols)
            ok &= q <= self.depth_gate
            sim = sim * np.exp(-0.5 * q)
        if dense:
            return 1.0 - sim, ok
        cost = np.ones(shape)
        cost[rows, cols] = 1.0 - sim
        allowed = np.zeros(shape, bool)
        allowed[rows, cols] = ok
        return cost, allowed

    def associate(self, pred: Predicted, dets: np.ndarray, z: np.ndarray) -> Association:
        c = self.config
        n, m = len(pred.ids), len(dets)
        gate, label, name = f"IoU >= {c.iou_threshold:g}", "1 - IoU", "iou"
        if c.use_depth:
            gate += f" and depth chi2 <= {self.depth_gate:.2f}"
            label, name = "1 - IoU * exp(-q/2)", "iou+depth"
        cost, allowed = self._overlap_costs(pred, dets, z)

        stages, rows_out, cols_out, costs_out, stage_of = [], [], [], [], []
        free = np.ones(m, dtype=bool)
        taken = np.zeros(n, dtype=bool)

        def keep(record: StageRecord, r: np.ndarray, k: np.ndarray) -> None:
            stage_of.append(np.full(len(r), len(stages), np.int64))
            stages.append(record)
            rows_out.append(r)
            cols_out.append(k)
            costs_out.append(record.matched_costs)
            free[k] = False
            taken[r] = True

        def overlap_stage(stage_name: str, rows: np.ndarray) -> None:
            cols = np.flatnonzero(free)
            keep(*self._stage(stage_name, label, gate, pred, rows, cols, _sub(cost, rows, cols), _sub(allowed, rows, cols)))

        def recovery_stage() -> None:
            # Confirmed tracks still unmatched (their predicted box has usually drifted during an
            # occlusion) against the confident detections left, by Mahalanobis distance.
            rows = np.flatnonzero(~taken & pred.confirmed)
            cols = np.flatnonzero(free & (dets[:, 6] >= c.recovery_min_score))
            if len(rows) == 0 or len(cols) == 0:
                empty = np.zeros((len(rows), len(cols)))
                keep(*self._stage("mahalanobis", "squared Mahalanobis distance", f"d2 <= {self.mahalanobis_gate:.2f}",
                                  pred, rows, cols, empty, empty.astype(bool)))
                return
            k = 4  # image part of the measurement: u, v, a, h
            R_img = self.measurement_noise(pred.x[rows])[:, :k, :k]
            mean_z, S = kalman.project(pred.x[rows], pred.P[rows], self.motion.H[:k], R_img)
            d2 = kalman.mahalanobis_sq(z[cols, :k], mean_z, S)
            if c.use_depth:
                # The depth term uses each detection's own variance, so a box whose depth is mixed
                # with an occluder's weighs little, while a clean depth still separates people.
                d2 = d2 + costs.depth_consistency(pred.x[rows, 4], pred.P[rows, 4, 4], z[cols, 4], self._det_depth_var(dets[cols]))
            keep(*self._stage("mahalanobis", "squared Mahalanobis distance", f"d2 <= {self.mahalanobis_gate:.2f}",
                              pred, rows, cols, d2, d2 <= self.mahalanobis_gate))

        recent = pred.time_since_update <= 1
        if c.confirmed_first:
            # Known people first: a person coming back from an occlusion is offered to their old
            # track before a tentative track born from their first re-detection can take them.
            overlap_stage(f"{name} recent", np.flatnonzero(recent & pred.confirmed))
            overlap_stage(f"{name} coasting", np.flatnonzero(~recent & pred.confirmed))
            recovery_stage()
            overlap_stage(f"{name} tentative", np.flatnonzero(~pred.confirmed))
        elif c.prioritise_recent:
            overlap_stage(f"{name} recent", np.flatnonzero(recent))
            overlap_stage(f"{name} coasting", np.flatnonzero(~recent))
            recovery_stage()
        else:
            overlap_stage(name, np.arange(n))
            recovery_stage()
        return Association(
            tuple(stages), np.concatenate(rows_out), np.concatenate(cols_out), np.concatenate(costs_out),
            np.concatenate(stage_of), np.flatnonzero(free),
        )


def _sub(matrix: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``matrix[np.ix_(rows, cols)]`` for ascending index arrays, taken one axis at a time.

    An axis whose indices are all of it is not copied (the first stage usually sees every
    detection), which matters when the matrices are large.
    """
    if len(rows) != matrix.shape[0]:
        matrix = matrix.take(rows, axis=0)
    if len(cols) != matrix.shape[1]:
        matrix = matrix.take(cols, axis=1)
    return matrix
