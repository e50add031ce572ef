"""A cascade stage's pair arithmetic as compiled kernels, each beside the numpy reference it equals.

Every stage of the depth tracker scores its tracks against its detections in three steps: the image
overlap (IoU of the boxes, grown by C-BIoU's buffer, times Hybrid-SORT's height overlap if asked), the
squared Mahalanobis distance and ``log det S`` in metres of the pairs both placed, and the hybrid cost and
gate made of them (with the score gap and heading terms). At a frame's few dozen pairs the references'
numpy calls were the cost, so each step is one numba kernel (``cache=True``, compiled on first use) doing
its reference's arithmetic in the reference's order, pair by pair: ``tests/test_pair_kernels.py`` holds
them equal. Heading agreement has its own kernel in :mod:`tracker.direction`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import costs
from .kernels import LazyKernels, jit, use_reference


@dataclass(frozen=True)
class PairTerms:
    """What a stage's cost and gate take beyond the image overlap (each term off where ``None``)."""

    #: ``(d2, log det, valid)`` of the pairs in metres: the placed pairs (valid) cost ``(1 - weight)(1 - similar)
    #: + weight clip(d, -gate, gate) / gate`` (d = d2 + log det) and pass when ``d <= gate`` with ``min_iou``,
    #: or when they overlap ``veto_iou`` (one for every track, or ``(N,)``: each track's own)
    metric: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    min_iou: float = 0.0
    veto_iou: float | np.ndarray = np.inf
    weight: float = 0.0
    gate: float = 1.0
    #: Hybrid-SORT's tracklet-confidence term, ``(N, M)``, weighted like the image part of the cost
    score_gap: np.ndarray | None = None
    score_weight: float = 0.0
    #: OC-SORT's heading agreement ``(N, M)``, times the detections' scores ``(M,)``
    agreement: np.ndarray | None = None
    det_scores: np.ndarray | None = None
    direction_weight: float = 0.0
    #: each track's image speed in box heights a frame ``(N,)``: slower tracks do not pass
    speed: np.ndarray | None = None
    min_speed: float = 0.0


# -- the numpy references ------------------------------------------------------------------------

def iou_block_reference(a: np.ndarray, b: np.ndarray, buffer: float, height_modulated: bool) -> tuple[np.ndarray, np.ndarray]:
    """IoU ``(N, M)`` of ``[x1, y1, x2, y2]`` boxes ``a`` and ``b``, both grown by ``buffer`` first, and the
    similarity the cost uses: the IoU, times the height IoU when ``height_modulated``."""
    if buffer > 0:
        a, b = costs.buffered(a, buffer), costs.buffered(b, buffer)
    iou = costs.iou_2d(a, b)
    return iou, (iou * costs.height_iou(a, b) if height_modulated else iou)


def mahalanobis_block_reference(mean: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray,
                                todo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared Mahalanobis distance and ``log det S`` ``(N, M)`` of detections ``z`` (M, k) with noise ``R``
    (M, k, k) from tracks at ``mean`` (N, k) with covariance ``P`` (N, k, k), for the pairs ``todo``; the
    others come back infinitely far, with ``log det`` 0."""
    d2, logdet = np.full(todo.shape, np.inf), np.zeros(todo.shape)
    r, k = np.nonzero(todo)
    if len(r):
        d2[r, k], logdet[r, k] = costs.mahalanobis_logdet(z[k] - mean[r], P[r] + R[k])
    return d2, logdet


def cost_and_gate_reference(iou: np.ndarray, similar: np.ndarray, iou_threshold: float,
                            terms: PairTerms) -> tuple[np.ndarray, np.ndarray]:
    """A stage's cost and gate ``(N, M)``: pairs not both placed in metres cost ``1 - similar`` and need
    ``iou_threshold``; ``terms`` says what else counts (:class:`PairTerms`)."""
    t = terms
    cost, allowed = 1.0 - similar, iou >= iou_threshold
    valid = np.zeros(cost.shape, bool)
    if t.metric is not None:
        d2, logdet, valid = t.metric
        dist = d2 + logdet
        hybrid = (1.0 - t.weight) * (1.0 - similar) + t.weight * np.clip(dist, -t.gate, t.gate) / t.gate
        cost = np.where(valid, hybrid, cost)
        veto = np.asarray(t.veto_iou, dtype=float)
        veto = veto[:, None] if veto.ndim == 1 else veto
        allowed = np.where(valid, ((dist <= t.gate) & (iou >= t.min_iou)) | (iou >= veto), allowed)
    if t.score_gap is not None:
        cost = cost + t.score_weight * np.where(valid, 1.0 - t.weight, 1.0) * t.score_gap
    if t.agreement is not None:
        cost = cost - t.direction_weight * t.agreement * t.det_scores[None, :]
    if t.speed is not None:
        allowed = allowed & (t.speed >= t.min_speed)[:, None]
    return cost, allowed


# -- the compiled kernels ------------------------------------------------------------------------

def iou_block(a: np.ndarray, b: np.ndarray, buffer: float, height_modulated: bool) -> tuple[np.ndarray, np.ndarray]:
    """:func:`iou_block_reference`, compiled (``similar`` is ``iou`` itself unless height-modulated)."""
    if use_reference():
        return iou_block_reference(a, b, buffer, height_modulated)
    n, m = len(a), len(b)
    iou = np.empty((n, m))
    similar = np.empty((n, m)) if height_modulated else iou
    _kernels["iou"](np.ascontiguousarray(a, dtype=float), np.ascontiguousarray(b, dtype=float), float(buffer),
                       height_modulated, iou, similar)
    return iou, similar


def mahalanobis_block(mean: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray,
                      todo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mahalanobis_block_reference`, compiled for positions on the ground (k = 2) or in 3D (k = 3)."""
    k = mean.shape[1]
    if k not in (2, 3) or use_reference():
        return mahalanobis_block_reference(mean, P, z, R, todo)
    d2, logdet = np.empty(todo.shape), np.empty(todo.shape)
    c = np.ascontiguousarray
    _kernels["mahalanobis"](c(mean, dtype=float), c(P, dtype=float), c(z, dtype=float), c(R, dtype=float),
                               c(todo, dtype=np.bool_), d2, logdet)
    return d2, logdet


def cost_and_gate(iou: np.ndarray, similar: np.ndarray, iou_threshold: float, terms: PairTerms) -> tuple[np.ndarray, np.ndarray]:
    """:func:`cost_and_gate_reference`, compiled."""
    if use_reference():
        return cost_and_gate_reference(iou, similar, iou_threshold, terms)
    t, c = terms, np.ascontiguousarray
    n, m = iou.shape
    none2, none1 = np.empty((0, 0)), np.empty(0)
    d2, logdet, valid = t.metric if t.metric is not None else (none2, none2, np.empty((0, 0), np.bool_))
    cost, allowed = np.empty((n, m)), np.empty((n, m), np.bool_)
    veto = np.array(np.broadcast_to(np.asarray(t.veto_iou, dtype=float), (n,)))  # a copy: never a read-only view (one more compile)
    _kernels["cost_and_gate"](
        c(iou, dtype=float), c(similar, dtype=float), float(iou_threshold), t.metric is not None, c(d2, dtype=float),
        c(logdet, dtype=float), c(valid, dtype=np.bool_), float(t.min_iou), veto, float(t.weight), float(t.gate),
        t.score_gap is not None, none2 if t.score_gap is None else c(t.score_gap, dtype=float), float(t.score_weight),
        t.agreement is not None, none2 if t.agreement is None else c(t.agreement, dtype=float),
        none1 if t.det_scores is None else c(t.det_scores, dtype=float), float(t.direction_weight),
        t.speed is not None, none1 if t.speed is None else c(t.speed, dtype=float), float(t.min_speed), cost, allowed)
    return cost, allowed


def _compile() -> dict:
    """The kernels: each the reference's arithmetic, one pair at a time."""
    compiled = jit()

    @compiled
    def iou_k(a, b, buffer, height_modulated, iou, similar):  # pragma: no cover  (compiled; the reference is what coverage reads)
        for i in range(a.shape[0]):
            a0, a1, a2, a3 = a[i, 0], a[i, 1], a[i, 2], a[i, 3]
            if buffer > 0:
                w, h = a2 - a0, a3 - a1
                a0, a1, a2, a3 = a0 - buffer * w, a1 - buffer * h, a2 + buffer * w, a3 + buffer * h
            area_a = (a2 - a0) * (a3 - a1)
            for j in range(b.shape[0]):
                b0, b1, b2, b3 = b[j, 0], b[j, 1], b[j, 2], b[j, 3]
                if buffer > 0:
                    w, h = b2 - b0, b3 - b1
                    b0, b1, b2, b3 = b0 - buffer * w, b1 - buffer * h, b2 + buffer * w, b3 + buffer * h
                w = min(a2, b2) - max(a0, b0)
                h = min(a3, b3) - max(a1, b1)
                inter = (0.0 if w <= 0.0 else w) * (0.0 if h <= 0.0 else h)  # NaN stays NaN, as np.maximum
                value = inter / (area_a + (b2 - b0) * (b3 - b1) - inter)
                iou[i, j] = value
                if height_modulated:
                    similar[i, j] = value * ((min(a3, b3) - max(a1, b1)) / (max(a3, b3) - min(a1, b1)))

    @compiled
    def mahalanobis_k(mean, P, z, R, todo, d2, logdet):  # pragma: no cover
        k = mean.shape[1]
        for i in range(todo.shape[0]):
            for j in range(todo.shape[1]):
                if not todo[i, j]:
                    d2[i, j], logdet[i, j] = np.inf, 0.0
                    continue
                if k == 2:
                    a, b, c = P[i, 0, 0] + R[j, 0, 0], P[i, 0, 1] + R[j, 0, 1], P[i, 1, 1] + R[j, 1, 1]
                    det = a * c - b * b
                    x, y = z[j, 0] - mean[i, 0], z[j, 1] - mean[i, 1]
                    d2[i, j] = (c * x * x - 2.0 * b * x * y + a * y * y) / det
                    logdet[i, j] = np.log(det)
                else:  # the adjugate, as costs.mahalanobis_logdet
                    s00, s01, s02 = P[i, 0, 0] + R[j, 0, 0], P[i, 0, 1] + R[j, 0, 1], P[i, 0, 2] + R[j, 0, 2]
                    s10, s11, s12 = P[i, 1, 0] + R[j, 1, 0], P[i, 1, 1] + R[j, 1, 1], P[i, 1, 2] + R[j, 1, 2]
                    s20, s21, s22 = P[i, 2, 0] + R[j, 2, 0], P[i, 2, 1] + R[j, 2, 1], P[i, 2, 2] + R[j, 2, 2]
                    c00 = s11 * s22 - s12 * s21
                    c01 = s12 * s20 - s10 * s22
                    c02 = s10 * s21 - s11 * s20
                    c11 = s00 * s22 - s02 * s20
                    c12 = s01 * s20 - s00 * s21
                    c22 = s00 * s11 - s01 * s10
                    det = s00 * c00 + s01 * c01 + s02 * c02
                    x, y, w = z[j, 0] - mean[i, 0], z[j, 1] - mean[i, 1], z[j, 2] - mean[i, 2]
                    q = c00 * x * x + c11 * y * y + c22 * w * w + 2.0 * (c01 * x * y + c02 * x * w + c12 * y * w)
                    d2[i, j] = q / det
                    logdet[i, j] = np.log(det)

    @compiled
    def cost_and_gate_k(iou, similar, iou_threshold, with_metric, d2, logdet, valid, min_iou, veto_iou, weight, gate,
                        with_score, score_gap, score_weight, with_heading, agreement, det_scores, direction_weight,
                        with_speed, speed, min_speed, cost, allowed):  # pragma: no cover
        for i in range(iou.shape[0]):
            fast = (not with_speed) or speed[i] >= min_speed
            for j in range(iou.shape[1]):
                placed = with_metric and valid[i, j]
                if placed:
                    dist = d2[i, j] + logdet[i, j]
                    clipped = dist
                    if clipped < -gate:
                        clipped = -gate
                    elif clipped > gate:
                        clipped = gate
                    value = (1.0 - weight) * (1.0 - similar[i, j]) + weight * clipped / gate
                    ok = ((dist <= gate) and (iou[i, j] >= min_iou)) or (iou[i, j] >= veto_iou[i])
                else:
                    value = 1.0 - similar[i, j]
                    ok = iou[i, j] >= iou_threshold
                if with_score:
                    value = value + score_weight * ((1.0 - weight) if placed else 1.0) * score_gap[i, j]
                if with_heading:
                    value = value - direction_weight * agreement[i, j] * det_scores[j]
                cost[i, j] = value
                allowed[i, j] = ok and fast

    return {"iou": iou_k, "mahalanobis": mahalanobis_k, "cost_and_gate": cost_and_gate_k}


_kernels = LazyKernels(_compile)
