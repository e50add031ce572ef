"""``depth``: the default tracker — SORT with each person located in metres, associated by score.

The state has an image part ``[u, v, w, h]`` (box centre and size, BoT-SORT's layout and
size-proportional noise) and, with depth, a metric part: the person's position on the ground
plane ``[x, y]`` (feet through the frame's ground homography, as UCMCTrack) or in 3D
``[x, y, z]`` (the box centre at its measured depth, in a world frame when the camera pose is
known), both with velocities. A detection's pixel noise is carried into metres through the
projection's Jacobian, so a far person is uncertain along the viewing ray and a near one is not;
people move with white-noise acceleration in metres per second squared, whatever the frame rate.
The acceleration noise adapts: when confident one-frame matches fit worse than the model says (a
moving camera nobody compensated, a rough self-calibration), it grows until they do not. Camera
motion is compensated: the image part by the frame's image motion (GMC), ground positions through
the homography, 3D positions by living in the world while the image box follows its projection.

Association follows ByteTrack's use of scores, over these stages:

1. ``confirmed`` — confirmed tracks against the confident detections. Where both sides have a
   metric position the cost mixes ``1 - IoU`` with the Mahalanobis distance plus ``log det S``
   (UCMCTrack's) and the pair must pass the metric gate: a person crossing in front of another
   cannot take their track. Elsewhere the cost is ``1 - IoU``.
2. ``low score`` — tracks matched a frame ago and still free, against the low-score detections
   (an occluded person scores low): such boxes continue tracks, never start one.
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

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from . import costs
from .assignment import gated_assignment
from .lifecycle import LifecycleConfig
from .motion import acceleration_block, constant_velocity
from .record import stage_record
from .boxes import with_depth
from .tracker import Association, Measurement, Predicted, StageMatch
from .view import CameraPose, View

Position = Literal["ground", "camera"]
ReportBox = Literal["filtered", "detection"]

#: metric variance of a track that has not been located in metres yet
_UNKNOWN_VAR = 1e8
#: the camera assumed when descriptors carry depth but the frame's view has no calibrated camera:
#: a 1000-pixel focal length, so positions are roughly metres and depth is exactly the descriptors'
NOMINAL_CAMERA = CameraPose(np.array([[1000.0, 0.0, 0.0], [0.0, 1000.0, 0.0], [0.0, 0.0, 1.0]]))
#: a box whose bottom lies this close to the image's bottom edge (a fraction of the image height) is cut off there
BORDER_FRACTION = 0.005


@dataclass(frozen=True)
class DepthConfig:
    """Parameters of the depth-aware tracker: one default for every dataset.

    Where each value comes from is said beside it. Published defaults were kept where they exist
    (ByteTrack's scores and IoU thresholds, UCMCTrack's gate and pixel noise); the rest was chosen
    on MOT17 train with its public FRCNN detections (4 sequences), with two lifecycle values
    (``min_hits``, ``report_after_gap``) set to keep MOT15's ID switches below the original SORT's,
    and checked, unchanged, on MOT15 train, MOT17 with YOLOX-X detections and calibrated cameras,
    KITTI val pedestrians and the synthetic scenes. Nothing in it names a dataset: the frame rate,
    the geometry and the depth source's noise come from the sequence.
    """

    use_depth: bool = True  #: False gives the 2D twin (the ablation of what depth adds)
    #: where the metric part lives: ``camera`` (3D from the descriptors' depth, through the frame's camera
    #: or a nominal one) or ``ground`` (feet through the frame's ground plane; without one, image only)
    position: Position = "camera"
    frame_rate: float = 30.0  #: frames per second of the sequence (sets time-based limits and noise)
    high_score: float = 0.6  #: detections at least this confident associate first (ByteTrack's value)
    low_score: float = 0.1  #: below this a detection is ignored; between the two it only continues tracks (ByteTrack)
    birth_score: float = 0.7  #: an unmatched detection starts a track only when this confident (ByteTrack)
    iou_threshold: float = 0.2  #: confirmed stage, pairs not located in metres: they need this IoU (BoT-SORT)
    low_score_iou_threshold: float = 0.5  #: low-score stage, same (ByteTrack)
    tentative_iou_threshold: float = 0.3  #: tentative stage, same (ByteTrack)
    #: coasting tracks still unmatched then try the confident detections left against the box they were
    #: last seen with (OC-SORT's recovery), pairs needing this IoU; ``None``: no such stage
    recovery_iou_threshold: float | None = 0.3
    #: in that stage, pairs judged in metres need this IoU with the last-seen box (MOT17 FRCNN: 0 over 0.1)
    recovery_metric_min_iou: float = 0.0
    #: metric gate on squared Mahalanobis distance plus ``log det S`` (UCMCTrack's threshold)
    metric_gate: float = 10.0
    metric_weight: float = 0.7  #: share of the metric term in a pair's cost, the rest ``1 - IoU`` (MOT17 FRCNN)
    #: pairs judged in metres still need this image IoU: MOT17 FRCNN is flat from 0 to 0.3, and 0.2 keeps
    #: MOT15's uncalibrated moving cameras (no frames for motion compensation) from trusting metres alone
    metric_min_iou: float = 0.2
    min_hits: int = 3  #: frames a track must be detected in (birth included) to be confirmed (SORT's; MOT15 switches)
    #: a track found again after missing, in a match another track could have had, is reported once
    #: matched this many frames running (OC-SORT makes every re-found track wait); chosen for MOT15's switches
    report_after_gap: int = 2
    #: a track hidden behind a nearer matched one is still reported at its prediction this long (0: never);
    #: MOT17 FRCNN +0.3 HOTA, synthetic +1.8, at the cost of MOT15's moving cameras -0.2
    report_hidden_seconds: float = 0.2
    max_age_seconds: float = 1.5  #: a confirmed track may go unmatched this long in the open (MOT17 FRCNN)
    #: the same limit in frames, SORT's ``max_age``: when set it replaces ``max_age_seconds``
    max_age: int | None = None
    #: and this long while a nearer matched track covers it, depth order telling who hides whom (MOT17 FRCNN)
    max_age_occluded_seconds: float = 3.0
    std_position: float = 1.0 / 20.0  #: image position noise as a fraction of box size (DeepSORT, BoT-SORT)
    std_velocity: float = 1.0 / 160.0  #: image velocity noise as a fraction of box size (DeepSORT, BoT-SORT)
    acceleration_std: float = 1.0  #: metres per second squared: how abruptly people change speed (UCMCTrack's order)
    initial_speed_std: float = 0.3  #: metres per second: a new track's speed uncertainty
    #: how fast the acceleration noise follows confident matches that fit worse than it predicts (0: fixed);
    #: it is what lets a car-mounted camera's sequence (MOT15 KITTI-13) keep its metric gate
    noise_adaptation: float = 0.3
    max_noise_scale: float = 1e4  #: the adaptive acceleration variance grows at most this many times
    foot_noise: float = 0.05  #: pixel noise of a box's foot (or centre) point, a fraction of its height (UCMCTrack)
    depth_noise_relative: float = 0.05  #: measured depth's std as a fraction of depth (the depth source's)
    depth_noise_absolute: float = 0.10  #: measured depth's std floor, metres
    #: where in a detection's depth range [z_min, z_max] the person is taken to be (1: far side,
    #: since what hides part of a person stands in front of them)
    depth_reference: float = 0.5
    depth_spread_weight: float = 1.0  #: how much the depth spread inside a box adds to its depth variance
    report_box: ReportBox = "filtered"  #: report the track's filtered box or the matched detection's
    #: a track found again after coasting is re-filtered through the gap from a straight-line path
    #: between its last and new detections (OC-SORT), so coasting does not leave its velocity wrong
    reupdate_after_gap: bool = True

    def __post_init__(self) -> None:
        if self.position not in ("ground", "camera"):
            raise ValueError(f"position must be 'ground' or 'camera', got {self.position!r}")
        if self.report_box not in ("filtered", "detection"):
            raise ValueError(f"report_box must be 'filtered' or 'detection', got {self.report_box!r}")
        if not self.low_score <= self.high_score <= self.birth_score:
            raise ValueError("scores must satisfy low_score <= high_score <= birth_score")
        if self.frame_rate <= 0:
            raise ValueError("frame_rate must be positive")
        if self.max_age is not None and self.max_age < 1:
            raise ValueError("max_age must be at least 1 frame")


class DepthModel:
    """Track model of the depth-aware tracker (see module docstring)."""

    def __init__(self, config: DepthConfig = DepthConfig()) -> None:
        self.config = config
        c = config
        self.uses_depth = c.use_depth
        self.reupdate_after_gap = c.reupdate_after_gap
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
        dt = 1.0 / fps
        # Per-frame units: velocities in metres per frame, so the acceleration variance is per frame^4.
        self._acc_var = (c.acceleration_std * dt * dt) ** 2
        self._speed_var = (c.initial_speed_std * dt) ** 2
        self.noise_scale = 1.0  #: current multiplier of the acceleration variance (adaptive)
        self._m = slice(4, 4 + self.metric_dim)  #: metric block of the measurement
        self._vm = slice(self.dim_z + 4, self.dim_z + 4 + self.metric_dim)  #: its velocities
        self._warped = np.r_[self._m, self._vm]  #: the state rows the ground warp moves: positions, then velocities
        self._median_nis = costs.chi2_quantile(0.5, max(self.metric_dim, 1))  #: what a consistent model's median NIS is

    # -- noise -----------------------------------------------------------------------------
    def _image_std(self, w: np.ndarray, h: np.ndarray, factor: float) -> list[np.ndarray]:
        return [factor * w, factor * h, factor * w, factor * h]

    def _diag(self, stds: list[np.ndarray]) -> np.ndarray:
        s = np.stack(stds, axis=1) ** 2
        out = np.zeros(s.shape + (s.shape[1],))
        idx = np.arange(s.shape[1])
        out[:, idx, idx] = s
        return out

    def process_noise(self, x: np.ndarray) -> np.ndarray:
        c = self.config
        w, h = x[:, 2], x[:, 3]
        k = self.metric_dim
        Q = self._diag(self._image_std(w, h, c.std_position) + [np.zeros_like(h)] * k
                       + self._image_std(w, h, c.std_velocity) + [np.zeros_like(h)] * k)
        if k:
            block = acceleration_block(self._acc_var * self.noise_scale)
            for a in range(k):
                i, j = 4 + a, self.dim_z + 4 + a
                Q[:, i, i], Q[:, i, j], Q[:, j, i], Q[:, j, j] = block[0, 0], block[0, 1], block[1, 0], block[1, 1]
        return Q

    def _det_depth(self, dets: np.ndarray) -> np.ndarray:
        w = self.config.depth_reference
        return (1.0 - w) * dets[:, 2] + w * dets[:, 5]

    def _det_depth_var(self, dets: np.ndarray) -> np.ndarray:
        """The depth source's noise plus the spread seen inside the box (a partly hidden person mixes in the occluder)."""
        c = self.config
        d = self._det_depth(dets)
        spread = (dets[:, 5] - dets[:, 2]) / 2.0
        return (c.depth_noise_relative * np.abs(d) + c.depth_noise_absolute) ** 2 + c.depth_spread_weight * spread**2

    # -- measurement -----------------------------------------------------------------------
    def measure(self, dets: np.ndarray, view: View) -> Measurement:
        c, m, k = self.config, len(dets), self.metric_dim
        w = dets[:, 3] - dets[:, 0]
        h = dets[:, 4] - dets[:, 1]
        u = (dets[:, 0] + dets[:, 3]) / 2.0
        z = np.full((m, self.dim_z), np.nan)
        z[:, 0], z[:, 1], z[:, 2], z[:, 3] = u, (dets[:, 1] + dets[:, 4]) / 2.0, w, h
        R = np.zeros((m, self.dim_z, self.dim_z))
        idx = np.arange(4)
        R[:, idx, idx] = np.stack(self._image_std(w, h, c.std_position), axis=1) ** 2
        if k and m:
            R[:, self._m, self._m] = np.eye(k)  # a placeholder where the position stays unknown (NaN in z)
            pos, cov = self._locate(dets, u, h, view)
            if pos is not None:
                known = np.isfinite(pos).all(axis=1)
                z[known, self._m] = pos[known]
                R[known, self._m, self._m] = cov[known]
        return Measurement(z, R)

    def _locate(self, dets: np.ndarray, u: np.ndarray, h: np.ndarray, view: View) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Metric positions ``(M, k)`` and covariances of detections in this view (None: it cannot tell)."""
        c = self.config
        var_px = (c.foot_noise * h) ** 2
        if c.position == "ground":
            if view.ground is None:
                return None, None
            cov = np.zeros((len(u), 2, 2))
            cov[:, 0, 0] = cov[:, 1, 1] = var_px
            pos, cov, _ = view.ground.locate(u, dets[:, 4], cov)
            if view.image_size is not None:
                # A box cut off by the image's bottom edge does not show where the feet are.
                height = view.image_size[1]
                cut = np.abs(dets[:, 4] - height) <= BORDER_FRACTION * height
                pos[cut] = np.nan
            return pos, cov
        v = (dets[:, 1] + dets[:, 4]) / 2.0
        pos, cov, _ = (view.camera or NOMINAL_CAMERA).locate(u, v, self._det_depth(dets), var_px, var_px, self._det_depth_var(dets))
        return pos, cov

    def initiate(self, meas: Measurement, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, k = self.config, self.metric_dim
        z = meas.z[cols]
        w, h = z[:, 2], z[:, 3]
        x0 = np.zeros((len(z), self.motion.dim_x))
        x0[:, : self.dim_z] = np.nan_to_num(z)
        P0 = self._diag(self._image_std(w, h, 2 * c.std_position) + [np.ones_like(h)] * k
                        + self._image_std(w, h, 10 * c.std_velocity) + [np.ones_like(h)] * k)
        if k:
            R = meas.noise(cols)
            known = np.isfinite(z[:, self._m]).all(axis=1)
            P0[:, self._m, self._m] = np.where(known[:, None, None], R[:, self._m, self._m], _UNKNOWN_VAR * np.eye(k))
            P0[:, self._vm, self._vm] = self._speed_var * np.eye(k)
        return x0, P0

    def before_predict(self, x: np.ndarray) -> np.ndarray:
        """Stop a shrinking box from reaching a non-positive size."""
        x = x.copy()
        for q in (2, 3):
            vq = self.dim_z + q
            x[x[:, q] + x[:, vq] <= 1.0, vq] = 0.0
        return x

    # -- camera motion ---------------------------------------------------------------------
    def compensate(self, x: np.ndarray, P: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray]:
        """Carry predictions along with the camera: the image motion (GMC) and, in 3D, the camera pose."""
        k = self.metric_dim
        if view.image_motion is not None and len(x):
            A, t = view.image_motion[:, :2], view.image_motion[:, 2]
            scale = math.sqrt(abs(np.linalg.det(A)))
            T = np.eye(self.motion.dim_x)
            for base in (0, self.dim_z):  # centre and its velocity turn with the image; sizes scale
                T[base:base + 2, base:base + 2] = A
                T[base + 2, base + 2] = T[base + 3, base + 3] = scale
            x = x @ T.T
            x[:, :2] += t
            P = T @ P @ T.T
            if k and self.config.position == "ground" and view.ground is not None:
                x, P = self._warp_ground(x, P, view, A, t)
        if k and self.config.position == "camera" and view.camera is not None and len(x):
            # The image box goes where its 3D position projects: the camera may have moved.
            known = np.flatnonzero(_located(P))
            if len(known):
                uv, depth = view.camera.project(x[known][:, self._m])
                ok = np.isfinite(uv).all(axis=1) & (depth > 0)
                rows = known[ok]
                x = x.copy()
                x[rows, 0:2] = uv[ok]
                x[rows, self.dim_z:self.dim_z + 2] = 0.0
        return x, P

    def _warp_ground(self, x: np.ndarray, P: np.ndarray, view: View, A: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Move ground positions by the image motion (project the feet, warp, locate again), as UCMCTrack does."""
        g = view.ground
        known = np.flatnonzero(_located(P))
        if len(known) == 0:
            return x, P
        xy = x[known][:, self._m]
        uv, depth, J_old = g.project_with_jacobian(xy)
        uv2 = uv @ A.T + t
        new, ok = g.locate_points(uv2[:, 0], uv2[:, 1])
        ok &= np.isfinite(uv).all(axis=1) & (depth > 0)
        rows = known[ok]
        if len(rows) == 0:
            return x, P
        J = np.linalg.inv(g.project_jacobian(new[ok])) @ A[None] @ J_old[ok]  # d(new)/d(old)
        x = x.copy()
        x[rows, self._vm] = np.einsum("nij,nj->ni", J, x[rows, self._vm])
        x[rows, self._m] = new[ok]
        # P' = T P T^T with T the identity but J on the positions and on their velocities: only those rows
        # and columns change, so the product is taken on them alone (the same sums, without the zeros)
        k = J.shape[-1]
        B = np.zeros((len(rows), 2 * k, 2 * k))
        B[:, :k, :k] = J
        B[:, k:, k:] = J
        moved = P[rows]
        moved[:, self._warped, :] = B @ moved[:, self._warped, :]
        moved[:, :, self._warped] = moved[:, :, self._warped] @ np.swapaxes(B, 1, 2)
        P = P.copy()
        P[rows] = moved
        return x, P

    # -- geometry --------------------------------------------------------------------------
    def _image_boxes(self, x: np.ndarray) -> np.ndarray:
        w, h = x[:, 2], x[:, 3]
        return np.stack([x[:, 0] - w / 2, x[:, 1] - h / 2, x[:, 0] + w / 2, x[:, 1] + h / 2], axis=1)

    def camera_depth(self, x: np.ndarray, view: View) -> np.ndarray:
        """Each track's distance along the optical axis, NaN where unknown."""
        out = np.full(len(x), np.nan)
        if not self.metric_dim:
            return out
        pos = x[:, self._m]
        if self.config.position == "ground" and view.ground is not None:
            out = view.ground.depth(pos)
        elif self.config.position == "camera":
            out = (view.camera or NOMINAL_CAMERA).depth(pos)
        return out

    def camera_points(self, x: np.ndarray, P: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray] | None:
        """Each track's metric position and covariance in camera metres, for a debugger to draw (None: unknown)."""
        if not self.metric_dim:
            return None
        m = self._m
        pos, cov = x[:, m], P[:, m, m]
        out = None
        if self.config.position == "ground" and view.ground is not None:
            out = view.ground.to_camera(pos, cov)
        elif self.config.position == "camera":
            out = (view.camera or NOMINAL_CAMERA).to_camera(pos, cov)
        if out is not None:
            unknown = ~_located(P)
            out[0][unknown] = np.nan
        return out

    def boxes(self, x: np.ndarray, last_dets: np.ndarray, view: View) -> np.ndarray:
        b = self._image_boxes(x)
        d = self.camera_depth(x, view)
        half = (last_dets[:, 5] - last_dets[:, 2]) / 2.0
        half = np.where(np.isfinite(half), half, 0.25)
        return with_depth(b, d - half, d + half)

    def output_boxes(self, x: np.ndarray, last_dets: np.ndarray, view: View) -> np.ndarray:
        boxes = self.boxes(x, last_dets, view)
        if self.config.report_box == "detection":
            boxes[:, [0, 1, 3, 4]] = last_dets[:, [0, 1, 3, 4]]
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
        known_t = _located(pred.P[rows])
        known_d = np.isfinite(meas.z[cols][:, m]).all(axis=1)
        valid = known_t[:, None] & known_d[None, :]
        shape = (len(rows), len(cols))
        todo = valid if wanted is None else valid & wanted
        d2, logdet = np.full(shape, np.inf), np.zeros(shape)
        if not todo.any():
            return d2, logdet, valid
        r, k = np.nonzero(todo)
        mean = pred.x[rows[r]][:, m]
        S = pred.P[rows[r]][:, m, m] + meas.noise(cols[k])[:, m, m]
        d2[r, k], logdet[r, k] = _mahalanobis(meas.z[cols[k]][:, m] - mean, S)
        return d2, logdet, valid

    def _costs(self, pred: Predicted, rows: np.ndarray, dets: np.ndarray, meas: Measurement, cols: np.ndarray,
               iou_threshold: float, boxes: np.ndarray | None = None, metric_min_iou: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Cost and gate of tracks ``rows`` (their predicted ``boxes``, or others given) against detections ``cols``."""
        c = self.config
        boxes = pred.boxes if boxes is None else boxes
        iou = costs.iou_2d(boxes[rows][:, [0, 1, 3, 4]], dets[cols][:, [0, 1, 3, 4]])
        cost, allowed = 1.0 - iou, iou >= iou_threshold
        if self.metric_dim and len(rows) and len(cols):
            min_iou = c.metric_min_iou if metric_min_iou is None else metric_min_iou
            # Pairs below the IoU a metric pair needs are out of the gate whatever their distance.
            d2, logdet, valid = self._metric_cost(pred, rows, meas, cols, iou >= min_iou if min_iou > 0 else None)
            dist = d2 + logdet
            g = c.metric_gate
            hybrid = (1.0 - c.metric_weight) * (1.0 - iou) + c.metric_weight * np.clip(dist, -g, g) / g
            cost = np.where(valid, hybrid, cost)
            allowed = np.where(valid, (dist <= g) & (iou >= min_iou), allowed)
        return cost, allowed

    def _label(self) -> str:
        """What a cost value means (pairs without a metric position on both sides cost ``1 - IoU``)."""
        if self.metric_dim:
            c = self.config
            return f"{1 - c.metric_weight:g}(1 - IoU) + {c.metric_weight:g} d/{c.metric_gate:g}, d = Mahalanobis^2 + log det S in metres"
        return "1 - IoU"

    def _gate(self, iou_threshold: float, metric_min_iou: float | None) -> str:
        """The gate of a stage, as the debugger shows it."""
        if not self.metric_dim:
            return f"IoU >= {iou_threshold:g}"
        c = self.config
        min_iou = c.metric_min_iou if metric_min_iou is None else metric_min_iou
        return f"in metres d <= {c.metric_gate:g} and IoU >= {min_iou:g}; not located: IoU >= {iou_threshold:g}"

    def _adapt_noise(self, pred: Predicted, rows: np.ndarray, meas: Measurement, cols: np.ndarray, iou: np.ndarray) -> None:
        """Scale the acceleration noise so confident one-frame matches fit as well as the model says."""
        c = self.config
        if not self.metric_dim or c.noise_adaptation <= 0 or len(rows) == 0:
            return
        sure = (pred.time_since_update[rows] == 1) & (iou >= 0.5)
        if not sure.any():
            return
        r, k = rows[sure], cols[sure]
        m = self._m
        valid = _located(pred.P[r]) & np.isfinite(meas.z[k][:, m]).all(axis=1)
        if not valid.any():
            return
        r, k = r[valid], k[valid]
        nis, _ = _mahalanobis(meas.z[k][:, m] - pred.x[r][:, m], pred.P[r][:, m, m] + meas.noise(k)[:, m, m])
        expected, rate, top, scale = self._median_nis, c.noise_adaptation, c.max_noise_scale, self.noise_scale
        for v in nis.tolist():  # multiplicative steps towards the expected value, one per match (plain floats: fast)
            scale = min(max(scale * (min(v, 50.0) / expected) ** rate, 1.0), top)
        self.noise_scale = scale

    def _match_stage(self, name: str, pred: Predicted, dets: np.ndarray, meas: Measurement, rows: np.ndarray,
                     cols: np.ndarray, iou_threshold: float, boxes: np.ndarray | None = None,
                     metric_min_iou: float | None = None) -> StageMatch:
        """One stage of the cascade: tracks ``rows`` against detections ``cols``, gated and solved."""
        cost, allowed = self._costs(pred, rows, dets, meas, cols, iou_threshold, boxes, metric_min_iou)
        a = gated_assignment(cost, allowed)
        contested = (allowed.sum(axis=0)[a.det_cols] > 1) | (allowed.sum(axis=1)[a.track_rows] > 1)
        record = stage_record(name, self._label(), self._gate(iou_threshold, metric_min_iou), pred.ids[rows], cols,
                              cost, allowed, a.track_rows, a.det_cols)
        return StageMatch(record, rows[a.track_rows], cols[a.det_cols], contested)

    def associate(self, pred: Predicted, dets: np.ndarray, meas: Measurement) -> Association:
        """ByteTrack's cascade (see the module docstring): each stage takes what the earlier ones left."""
        c = self.config
        n, m = len(pred.ids), len(dets)
        score = dets[:, 6]
        high = score >= c.high_score
        low = (score >= c.low_score) & ~high

        first = self._match_stage("confirmed", pred, dets, meas, np.flatnonzero(pred.confirmed), np.flatnonzero(high), c.iou_threshold)
        if len(first.track_rows):
            r, k = first.track_rows, first.det_cols
            self._adapt_noise(pred, r, meas, k, costs.iou_2d_pairs(pred.boxes[r][:, [0, 1, 3, 4]], dets[k][:, [0, 1, 3, 4]]))
        done = [first]

        free_tracks, free_dets = StageMatch.left_over(n, m, done)
        recent = pred.confirmed & free_tracks & (pred.time_since_update <= 1)
        done.append(self._match_stage("low score", pred, dets, meas, np.flatnonzero(recent), np.flatnonzero(low & free_dets),
                                      c.low_score_iou_threshold))
        if c.recovery_iou_threshold is not None and pred.last_boxes is not None:
            free_tracks, free_dets = StageMatch.left_over(n, m, done)
            lost = pred.confirmed & free_tracks & (pred.time_since_update > 1)
            done.append(self._match_stage("last seen", pred, dets, meas, np.flatnonzero(lost), np.flatnonzero(high & free_dets),
                                          c.recovery_iou_threshold, pred.last_boxes, c.recovery_metric_min_iou))
        _, free_dets = StageMatch.left_over(n, m, done)
        done.append(self._match_stage("tentative", pred, dets, meas, np.flatnonzero(~pred.confirmed), np.flatnonzero(high & free_dets),
                                      c.tentative_iou_threshold))

        _, free_dets = StageMatch.left_over(n, m, done)
        return Association.cascade(
            done, np.flatnonzero(free_dets & (score >= c.low_score)), births=np.flatnonzero(free_dets & (score >= c.birth_score)),
            diagnostics={"motion_noise_scale": self.noise_scale} if self.metric_dim else None,
        )


def _located(P: np.ndarray) -> np.ndarray:
    """Which tracks have been placed in metres (a track born without a position keeps a huge variance)."""
    return P[:, 4, 4] < _UNKNOWN_VAR / 10


def _mahalanobis(diff: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared Mahalanobis distances and ``log det S`` of differences ``(..., k)`` under covariances ``(..., k, k)``.

    Closed forms for 2x2 (the ground plane) and 3x3 (3D) matrices, where nearly all of the association's
    arithmetic goes; Cholesky for any other size.
    """
    if diff.shape[-1] == 2:
        a, b, c = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
        det = a * c - b * b
        x, y = diff[..., 0], diff[..., 1]
        return (c * x * x - 2.0 * b * x * y + a * y * y) / det, np.log(det)
    if diff.shape[-1] == 3:  # the adjugate: 3D positions (depth maps, KITTI)
        s = S
        c00 = s[..., 1, 1] * s[..., 2, 2] - s[..., 1, 2] * s[..., 2, 1]
        c01 = s[..., 1, 2] * s[..., 2, 0] - s[..., 1, 0] * s[..., 2, 2]
        c02 = s[..., 1, 0] * s[..., 2, 1] - s[..., 1, 1] * s[..., 2, 0]
        c11 = s[..., 0, 0] * s[..., 2, 2] - s[..., 0, 2] * s[..., 2, 0]
        c12 = s[..., 0, 1] * s[..., 2, 0] - s[..., 0, 0] * s[..., 2, 1]
        c22 = s[..., 0, 0] * s[..., 1, 1] - s[..., 0, 1] * s[..., 1, 0]
        det = s[..., 0, 0] * c00 + s[..., 0, 1] * c01 + s[..., 0, 2] * c02
        x, y, z = diff[..., 0], diff[..., 1], diff[..., 2]
        q = c00 * x * x + c11 * y * y + c22 * z * z + 2.0 * (c01 * x * y + c02 * x * z + c12 * y * z)
        return q / det, np.log(det)
    L = np.linalg.cholesky(S)
    sol = np.linalg.solve(L, diff[..., None])[..., 0]
    return np.sum(sol * sol, axis=-1), 2.0 * np.sum(np.log(np.diagonal(L, axis1=-2, axis2=-1)), axis=-1)
