"""``depth``: the default tracker — SORT with each person located in metres, associated by score.

The state has an image part ``[u, v, w, h]`` (box centre and size, BoT-SORT's layout and
size-proportional noise) and, with depth, a metric part: the person on the ground plane or in 3D,
with velocities (``depth_metric``). People move with white-noise acceleration in metres per second
squared, in one of two modes, steady or manoeuvring, whose filters run side by side (an IMM,
``imm``); the acceleration noise also adapts to the sequence (``depth_noise``). Camera motion is
compensated.

Association follows ByteTrack's use of scores, over these stages (``STAGES``, run by
``association.run_cascade``):

1. ``confirmed`` — confirmed tracks against the confident detections. Where both sides have a
   metric position the cost mixes ``1 - IoU`` with the Mahalanobis distance plus ``log det S``
   (UCMCTrack's) and the pair must pass the metric gate unless the boxes overlap well: a person
   crossing in front of another cannot take their track. Elsewhere the cost is ``1 - IoU``. Every
   pair also pays for the difference between the detection's score and the track's extrapolated one
   (Hybrid-SORT's tracklet confidence).
2. ``low score`` — tracks matched a frame ago and still free, against the low-score detections
   (an occluded person scores low): such boxes continue tracks, never start one.
   ``buffered`` — confirmed tracks still free that move fast for their size (dancers) then meet the
   confident detections left by the IoU of boxes grown on every side (C-BIoU's buffer, ``buffered_stage``).
3. ``last seen`` — coasting tracks still free, against the confident detections left, by the box
   they were last seen with (OC-SORT's recovery) and by metres.
4. ``tentative`` — new tracks against the confident detections left, by IoU.
5. The confident detections still left start tracks when they score high enough.

A track found again after coasting is re-filtered through the gap (OC-SORT's re-update, in the
shared loop), and shown again at once unless another track could have had its detection.
Confirmed tracks survive ``max_age_seconds`` unmatched in the open, longer while a nearer track
hides them, and are reported at their prediction for a moment while hidden.
With ``use_depth=False`` it is its own 2D twin: the image part alone, the same stages and lifecycle.
"""

from __future__ import annotations

import numpy as np

from . import costs, pair_kernels, direction
from .association import Association, Measurement, Predicted, StageMatch, StageSpec, run_cascade
from .boxes import IMAGE_BOX, image_centres, moved_boxes, with_depth
from .depth_config import DepthConfig, Position, ReportBox  # noqa: F401  (the tracker's settings live there)
from .depth_metric import NOMINAL_CAMERA, UNKNOWN_VAR, MetricPlacement, located  # noqa: F401
from .depth_noise import MotionNoise, diagonal, image_std
from .lifecycle import LifecycleConfig
from .motion import constant_velocity
from .track_motion import TrackMotionConfig
from .view import View


def stages(c: DepthConfig, recovery_min_iou) -> tuple[StageSpec, ...]:
    """The cascade of the module docstring, as data (``recovery_min_iou`` is read when the stage runs)."""
    out = [StageSpec("confirmed", "confirmed", "high", c.iou_threshold),
           StageSpec("low score", "recent", "low", c.low_score_iou_threshold)]
    if c.buffered_stage > 0:
        out.append(StageSpec("buffered", "confirmed", "high", c.iou_threshold, buffer=c.buffered_stage,
                             min_speed=c.buffered_stage_motion))
    if c.recovery_iou_threshold is not None:
        out.append(StageSpec("last seen", "lost", "high", c.recovery_iou_threshold, "last_seen", recovery_min_iou))
    out.append(StageSpec("tentative", "tentative", "high", c.tentative_iou_threshold))
    return tuple(out)


class DepthModel:
    """Track model of the depth-aware tracker (see module docstring)."""

    def __init__(self, config: DepthConfig = DepthConfig()) -> None:
        self.config = c = config
        self.uses_depth = c.use_depth
        self.reupdate_after_gap = c.reupdate_after_gap
        self.track_motion = TrackMotionConfig() if c.image_motion_from_tracks else None
        self.high_score = c.high_score
        self.metric_dim = (2 if c.position == "ground" else 3) if c.use_depth else 0
        metric = ["x", "y", "z"][: self.metric_dim]
        measured = ["u", "v", "w", "h"] + metric
        self.position_names = ("u", "v")
        ones = {name: 1.0 for name in measured + ["v" + m for m in measured]}
        # Image noise is per track (it scales with box size) and metric noise is white-noise
        # acceleration; the builder's unit matrices fix the structure.
        self.motion = constant_velocity(
            measured, measured, measurement_var=ones, process_var=ones, initial_var=ones,
            acceleration_var={m: 1.0 for m in metric},
        )
        self.dim_z = len(measured)
        fps = c.frame_rate
        self.lifecycle = LifecycleConfig(
            max_age=c.max_age if c.max_age is not None else max(1, round(c.max_age_seconds * fps)), min_hits=c.min_hits, report_rule="confirmed",
            max_age_tentative=0,
            max_age_occluded=max(1, round(c.max_age_occluded_seconds * fps)) if c.use_depth else None,
            report_after_gap=c.report_after_gap,
            report_hidden=round(c.report_hidden_seconds * fps) if c.use_depth else 0,
        )
        self._speed_var = (c.initial_speed_std * (1.0 / fps)) ** 2
        self.noise = MotionNoise(c, self.metric_dim, self.dim_z, self.motion.dim_x)
        self.noise_modes = self.noise.modes
        self.place = MetricPlacement(c, self.metric_dim, self.dim_z, self.motion.dim_x)
        self._m, self._vm = self.place.m, self.place.vm
        names = self.motion.state_names
        self._speed_of = (names.index("vu"), names.index("vv"), names.index("h"))  #: image velocity and box height
        #: each track's score before its last (Hybrid-SORT's tracklet confidence extrapolates from the two)
        #: and the centres of its observations before its last (OC-SORT's heading, ``direction``)
        self.memory_names = (("score_before",) if c.score_weight > 0 else ()) + (direction.NAMES if c.direction_weight > 0 else ())
        self._history = slice(int(c.score_weight > 0), len(self.memory_names))
        self.stages = stages(c, self._recovery_min_iou)
        #: feet on the ground plane are vetoed only below this overlap; measured depth vetoes at any overlap
        self._veto_max_iou = c.metric_veto_max_iou if c.position == "ground" else np.inf
        #: each stage's cost label and gate text, written once (the settings are frozen); a stage whose IoU floor
        #: moves with the noise has its gate written when it runs
        self._stage_texts = {spec: (self._label(spec.buffer), self._gate(spec.iou_threshold, spec.metric_min_iou, spec.min_speed))
                             for spec in self.stages if not callable(spec.metric_min_iou)}

    @property
    def noise_scale(self) -> float:
        """Current multiplier of the acceleration variance (adaptive)."""
        return self.noise.scale

    # -- what the loop asks of a model ------------------------------------------------------
    def initial_memory(self, n: int) -> np.ndarray:
        return np.full((n, len(self.memory_names)), np.nan)  # a new track has only its birth score

    def process_noise(self, x: np.ndarray, memory: np.ndarray | None = None) -> np.ndarray:
        return self.noise.process(x)

    def modal_noise(self, x: np.ndarray, memory: np.ndarray | None = None) -> np.ndarray:
        """The part of the process noise the motion modes scale: the metric acceleration."""
        return self.noise.modal(x)

    def measure(self, dets: np.ndarray, view: View) -> Measurement:
        c, m, k = self.config, len(dets), self.metric_dim
        w = dets[:, 3] - dets[:, 0]
        h = dets[:, 4] - dets[:, 1]
        u = (dets[:, 0] + dets[:, 3]) / 2.0
        z = np.full((m, self.dim_z), np.nan)
        z[:, 0], z[:, 1], z[:, 2], z[:, 3] = u, (dets[:, 1] + dets[:, 4]) / 2.0, w, h
        R = np.zeros((m, self.dim_z, self.dim_z))
        idx = np.arange(4)
        R[:, idx, idx] = np.stack(image_std(w, h, c.std_position), axis=1) ** 2 * self.noise.measurement_scale
        if k and m:
            R[:, self._m, self._m] = np.eye(k)  # a placeholder where the position stays unknown (NaN in z)
            pos, cov = self.place.locate(dets, u, h, view)
            if pos is not None:
                known = np.isfinite(pos).all(axis=1)
                z[known, self._m] = pos[known]
                R[known, self._m, self._m] = cov[known]
        return Measurement(z, R)

    def initiate(self, meas: Measurement, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, k = self.config, self.metric_dim
        z = meas.z[cols]
        w, h = z[:, 2], z[:, 3]
        x0 = np.zeros((len(z), self.motion.dim_x))
        x0[:, : self.dim_z] = np.nan_to_num(z)
        P0 = diagonal(image_std(w, h, 2 * c.std_position) + [np.ones_like(h)] * k
                      + image_std(w, h, 10 * c.std_velocity) + [np.ones_like(h)] * k)
        if k:
            R = meas.noise(cols)
            known = np.isfinite(z[:, self._m]).all(axis=1)
            P0[:, self._m, self._m] = np.where(known[:, None, None], R[:, self._m, self._m], UNKNOWN_VAR * np.eye(k))
            P0[:, self._vm, self._vm] = self._speed_var * np.eye(k)
        return x0, P0

    def before_predict(self, x: np.ndarray) -> np.ndarray:
        """Stop a shrinking box from reaching a non-positive size."""
        x = x.copy()
        for q in (2, 3):
            vq = self.dim_z + q
            x[x[:, q] + x[:, vq] <= 1.0, vq] = 0.0
        return x

    def compensate(self, x: np.ndarray, P: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray]:
        return self.place.compensate(x, P, view)

    def compensate_observations(self, last_dets: np.ndarray, memory: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray]:
        """Last detections and headings moved by the image motion, as Deep OC-SORT moves its observations."""
        if view.image_motion is None or not self.config.observations_follow_camera or not len(last_dets):
            return last_dets, memory
        if self.config.direction_weight > 0:  # (the heading's centres; the score kept before them does not move)
            memory = memory.copy()
            memory[:, self._history] = direction.moved_history(memory[:, self._history], view.image_motion)
        return moved_boxes(last_dets, view.image_motion), memory

    def camera_depth(self, x: np.ndarray, view: View) -> np.ndarray:
        return self.place.camera_depth(x, view)

    def camera_points(self, x: np.ndarray, P: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray] | None:
        return self.place.camera_points(x, P, view)

    def detection_points(self, meas: Measurement, view: View) -> tuple[np.ndarray, np.ndarray] | None:
        """Each detection's metric position and noise in camera metres (NaN: not placed), for the top view."""
        if not self.metric_dim:
            return None
        return self.place.to_camera(meas.z[:, self._m], meas.R[:, self._m, self._m], view)

    def gate_regions(self, pred: Predicted, view: View) -> np.ndarray | None:
        """Each predicted track's metric gate in camera metres (see :meth:`MetricPlacement.gate_regions`)."""
        if not self.metric_dim:
            return None
        return self.place.gate_regions(pred.x, pred.P, pred.boxes, self.config.metric_gate, view)

    def _image_boxes(self, x: np.ndarray) -> np.ndarray:
        w, h = x[:, 2], x[:, 3]
        return np.stack([x[:, 0] - w / 2, x[:, 1] - h / 2, x[:, 0] + w / 2, x[:, 1] + h / 2], axis=1)

    def boxes(self, x: np.ndarray, last_dets: np.ndarray, view: View) -> np.ndarray:
        b = self._image_boxes(x)
        d = self.camera_depth(x, view)
        half = (last_dets[:, 5] - last_dets[:, 2]) / 2.0
        half = np.where(np.isfinite(half), half, 0.25)
        return with_depth(b, d - half, d + half)

    def output_boxes(self, x: np.ndarray, last_dets: np.ndarray, view: View) -> np.ndarray:
        boxes = self.boxes(x, last_dets, view)
        if self.config.report_box == "detection":
            boxes[:, IMAGE_BOX] = last_dets[:, IMAGE_BOX]
        return boxes

    def occluded(self, x: np.ndarray, last_dets: np.ndarray, matched: np.ndarray, missed: np.ndarray, view: View) -> np.ndarray:
        """Which missed tracks are hidden: half their predicted box covered by a matched track nearer by 0.5 m."""
        if not self.uses_depth or len(matched) == 0:
            return np.zeros(len(missed), bool)
        a, b = self._image_boxes(x[missed]), self._image_boxes(x[matched])
        depth = self.camera_depth(x, view)
        w = np.maximum(0, np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]))
        h = np.maximum(0, np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]))
        cover = w * h / np.maximum((a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1]), 1e-9)[:, None]
        nearer = depth[matched][None, :] < depth[missed][:, None] - 0.5
        return ((cover >= 0.5) & nearer).any(axis=1)

    # -- association -----------------------------------------------------------------------
    def _metric_cost(self, pred: Predicted, rows: np.ndarray, meas: Measurement, cols: np.ndarray,
                     wanted: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Squared Mahalanobis distance, ``log det S`` and which pairs both have a metric position, ``(N, M)`` each.

        With ``wanted`` (N, M) only those pairs are computed; the others come back infinitely far.
        """
        m = self._m
        known_t = located(pred.P[rows])
        z = meas.z[cols][:, m]
        valid = known_t[:, None] & np.isfinite(z).all(axis=1)[None, :]
        todo = valid if wanted is None else valid & wanted
        R = meas.noise(cols)
        R = R[:, m, m] if R.ndim == 3 else np.broadcast_to(R[m, m], (len(cols),) + R[m, m].shape)
        d2, logdet = pair_kernels.mahalanobis_block(pred.x[rows][:, m], pred.P[rows][:, m, m], z, R, todo)
        return d2, logdet, valid

    def _costs(self, pred: Predicted, rows: np.ndarray, dets: np.ndarray, meas: Measurement, cols: np.ndarray,
               iou_threshold: float, boxes: np.ndarray | None = None, metric_min_iou: float | None = None,
               buffer: float = 0.0, min_speed: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Cost and gate of tracks ``rows`` (their predicted ``boxes``, or others given) against detections ``cols``,
        the boxes grown by ``buffer`` first; with ``min_speed`` only tracks that fast for their height pass
        (:mod:`tracker.pair_kernels` says how the terms combine)."""
        if len(rows) == 0 or len(cols) == 0:  # most stages of most frames: nothing to pair, nothing to compute
            return np.ones((len(rows), len(cols))), np.zeros((len(rows), len(cols)), bool)
        c = self.config
        boxes = pred.boxes if boxes is None else boxes
        # grown boxes that overlap well pass the metric gate too: that is where the buffered stage's gain is
        iou, similar = pair_kernels.iou_block(boxes[rows][:, IMAGE_BOX], dets[cols][:, IMAGE_BOX], buffer, c.height_modulated_iou)
        metric, min_iou = None, 0.0
        if self.metric_dim:
            min_iou = c.metric_min_iou if metric_min_iou is None else metric_min_iou
            # Pairs below the IoU a metric pair needs are out of the gate whatever their distance.
            metric = self._metric_cost(pred, rows, meas, cols, iou >= min_iou if min_iou > 0 else None)
        gap = self._score_gap(pred, rows, dets, cols) if c.score_weight > 0 else None
        agree = None
        if c.direction_weight > 0:
            last = pred.last_boxes[rows]
            sure = c.direction_sure_motion * (last[:, 4] - last[:, 1]) if c.direction_sure_motion > 0 else None
            agree = direction.consistency(pred.memory[rows][:, self._history], image_centres(last), image_centres(dets[cols]), sure)
        speed = None
        if min_speed > 0:
            vu, vv, h = self._speed_of
            x = pred.x[rows]
            speed = np.hypot(x[:, vu], x[:, vv]) / x[:, h]
        return pair_kernels.cost_and_gate(iou, similar, iou_threshold, pair_kernels.PairTerms(
            metric=metric, min_iou=min_iou, veto_iou=self._veto_iou(pred, rows, iou_threshold), weight=c.metric_weight, gate=c.metric_gate,
            score_gap=gap, score_weight=c.score_weight, agreement=agree, det_scores=dets[cols, 6],
            direction_weight=c.direction_weight, speed=speed, min_speed=min_speed))

    def _score_gap(self, pred: Predicted, rows: np.ndarray, dets: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """``|s_det - s_track|``: the track's next score extrapolated from its last two (Hybrid-SORT's TCM)."""
        last = pred.last_scores[rows]
        before = pred.memory[rows, 0]
        expected = np.clip(2.0 * last - np.where(np.isfinite(before), before, last), self.config.low_score, 1.0)
        return np.abs(expected[:, None] - dets[cols][None, :, 6])

    def _recovery_min_iou(self) -> float:
        """The IoU a recovery judged in metres needs: none while the metric model fits, up to the untrusted one as
        its noise has had to grow (a moving camera nobody compensated: metres alone then mislead)."""
        c = self.config
        lo, hi = c.recovery_metric_min_iou, c.recovery_metric_min_iou_untrusted
        return lo + (hi - lo) * (1.0 - 1.0 / max(self.noise.scale, 1.0))

    def _manoeuvring_veto(self, iou_threshold: float) -> float | None:
        """The veto overlap of a track as likely manoeuvring as not, in a stage asking ``iou_threshold`` of every
        pair (never below it); None where every track has the same veto (no modes, measured depth, off, or no lower)."""
        low = self.config.metric_veto_max_iou_manoeuvring
        if low is None or self.noise_modes is None or not np.isfinite(self._veto_max_iou):
            return None
        low = max(low, iou_threshold)
        return low if low < self._veto_max_iou else None

    def _veto_iou(self, pred: Predicted, rows: np.ndarray, iou_threshold: float) -> float | np.ndarray:
        """The overlap above which tracks ``rows`` pass the metric gate whatever the metres say: lower for a track
        as it is likelier manoeuvring (the last motion mode), whose foot point moves though its feet may not."""
        v, low = self._veto_max_iou, self._manoeuvring_veto(iou_threshold)
        if low is None or pred.mode_prior is None:
            return v
        return v - (v - low) * np.minimum(2.0 * pred.mode_prior[rows, -1], 1.0)

    def _texts(self, spec: StageSpec, min_iou: float | None) -> tuple[str, str]:
        """A stage's cost label and gate as the debugger shows them."""
        return self._stage_texts.get(spec) or (self._label(spec.buffer), self._gate(spec.iou_threshold, min_iou, spec.min_speed))

    def _label(self, buffer: float = 0.0) -> str:
        """What a cost value means (pairs without a metric position on both sides cost ``1 - IoU``)."""
        c = self.config
        score = f" + {c.score_weight:g} |score gap|" if c.score_weight > 0 else ""
        iou = "IoU x height IoU" if c.height_modulated_iou else "IoU"
        iou = f"{iou} of boxes grown {buffer:g}" if buffer > 0 else iou
        heading = f" - {c.direction_weight:g} score x heading agreement" if c.direction_weight > 0 else ""
        if self.metric_dim:
            return (f"{1 - c.metric_weight:g}(1 - {iou}{score}) + {c.metric_weight:g} d/{c.metric_gate:g}{heading}, "
                    "d = Mahalanobis^2 + log det S in metres")
        return f"1 - {iou}{score}{heading}"

    def _gate(self, iou_threshold: float, metric_min_iou: float | None, min_speed: float = 0.0) -> str:
        """The gate of a stage, as the debugger shows it."""
        fast = f"; only tracks moving >= {min_speed:g} of their height a frame" if min_speed > 0 else ""
        if not self.metric_dim:
            return f"IoU >= {iou_threshold:g}{fast}"
        c = self.config
        min_iou = c.metric_min_iou if metric_min_iou is None else metric_min_iou
        overlap = f", or IoU >= {self._veto_max_iou:g}" if np.isfinite(self._veto_max_iou) else ""
        low = self._manoeuvring_veto(iou_threshold)
        if low is not None:
            overlap += f" ({low:g} for a track as likely manoeuvring as not)"
        return f"in metres d <= {c.metric_gate:g} and IoU >= {min_iou:g}{overlap}; not located: IoU >= {iou_threshold:g}{fast}"

    def _adapt_noise(self, pred: Predicted, dets: np.ndarray, meas: Measurement, stage: StageMatch) -> None:
        """After the first stage: confident one-frame matches tell the noise how well the model fits, the image
        measurement noise by their boxes and the acceleration noise by their metric positions."""
        c = self.config
        metric = self.metric_dim and c.noise_adaptation > 0
        if stage.record.name != "confirmed" or len(stage.track_rows) == 0 or not (metric or c.measurement_noise_adaptation > 0):
            return
        rows, cols = stage.track_rows, stage.det_cols
        iou = costs.iou_2d_pairs(pred.boxes[rows][:, IMAGE_BOX], dets[cols][:, IMAGE_BOX])
        sure = (pred.time_since_update[rows] == 1) & (iou >= 0.5)
        r, k = rows[sure], cols[sure]
        if self.noise.adapts_measurement(len(r)):
            img = slice(0, 4)
            nis, _ = costs.mahalanobis_logdet(meas.z[k][:, img] - pred.x[r][:, img], pred.P[r][:, img, img] + meas.noise(k)[:, img, img])
            self.noise.adapt_measurement(nis)
        if not metric:
            return
        m = self._m
        valid = located(pred.P[r]) & np.isfinite(meas.z[k][:, m]).all(axis=1)
        if valid.any():
            r, k = r[valid], k[valid]
            nis, _ = costs.mahalanobis_logdet(meas.z[k][:, m] - pred.x[r][:, m], pred.P[r][:, m, m] + meas.noise(k)[:, m, m])
            self.noise.adapt(nis)

    def associate(self, pred: Predicted, dets: np.ndarray, meas: Measurement) -> Association:
        """ByteTrack's cascade (see the module docstring): each stage takes what the earlier ones left."""
        c = self.config
        score = dets[:, 6]
        high = score >= c.high_score
        low = (score >= c.low_score) & ~high

        def stage_costs(spec: StageSpec, rows: np.ndarray, cols: np.ndarray, boxes: np.ndarray | None):
            min_iou = spec.metric_min_iou() if callable(spec.metric_min_iou) else spec.metric_min_iou
            cost, allowed = self._costs(pred, rows, dets, meas, cols, spec.iou_threshold, boxes, min_iou, spec.buffer, spec.min_speed)
            return (cost, allowed, *self._texts(spec, min_iou))

        done = run_cascade(self.stages, pred, high, low, stage_costs, after=lambda s: self._adapt_noise(pred, dets, meas, s))
        _, free_dets = StageMatch.left_over(len(pred.ids), len(dets), done)
        return Association.cascade(
            done, np.flatnonzero(free_dets & (score >= c.low_score)), births=np.flatnonzero(free_dets & (score >= c.birth_score)),
            diagnostics=self._diagnostics(),
            memory=self._remember(pred, done),
        )

    def _diagnostics(self) -> dict[str, float] | None:
        """The adaptive noise scales, for the debugger's plots."""
        out = {"motion_noise_scale": self.noise.scale} if self.metric_dim else {}
        if self.config.measurement_noise_adaptation > 0:
            out["measurement_noise_scale"] = self.noise.measurement_scale
        return out or None

    def _remember(self, pred: Predicted, done: list[StageMatch]) -> np.ndarray | None:
        """A matched track's last score becomes its score before; unmatched tracks keep theirs."""
        if not self.memory_names:
            return None
        memory = pred.memory.copy()
        rows = np.concatenate([s.track_rows for s in done])
        if self.config.score_weight > 0:
            memory[rows, 0] = pred.last_scores[rows]
        if self.config.direction_weight > 0:
            memory[rows, self._history] = direction.remembered(memory[rows, self._history], image_centres(pred.last_boxes[rows]))
        return memory
