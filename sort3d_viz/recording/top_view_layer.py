"""What the top view adds to a lane's 3D entities: where the tracker placed each detection in metres, the noise of
those no track took, and the metric gates where a gate decides who is lost; the field of view, and the views'
framing on the people of the first frames."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import rerun as rr

from tracker import StepRecord

from ..id_lookup import among
from ..camera import PinholeCamera
from ..events import Event
from . import layout as L
from .columns import colours_array
from .geometry import chi_scale, ellipsoid_axes
from .lane_log import LaneLog
from .palette import track_colour
from .top_view import field_of_view, view_depth

FRAMING_FRAMES = 15  #: the 3D and top views open framed on the people placed in this many first frames with any


class TopViewLayer:
    """One lane's top-view entities (drawing every gate and every noise cost a quarter more file, so only those
    where a gate decides are drawn)."""

    def __init__(self, out: LaneLog, camera: PinholeCamera, shares: bool) -> None:
        self.out, self.camera, self.shares = out, camera, shares
        self.confidence = out.file.options.confidence
        self._fov_logged = False
        self._framing_points: list[np.ndarray] = []  #: the people placed in the first frames, to frame the views on

    def on_frame(self, record: StepRecord, det_centres: np.ndarray, recent: Iterable[Event], pose: np.ndarray | None) -> None:
        """``det_centres``: the detections back-projected (placed where the tracker did not place them);
        ``recent``: the events on screen, whose tracks' gates are drawn."""
        out, file = self.out, self.out.file
        dets = record.detection_points
        framing = self.shares and not file.framed
        if not self._fov_logged or framing:  # the first frames only
            located = det_centres if dets is None else dets
            placed = located[np.isfinite(located).all(axis=1)]
            if not self._fov_logged and len(placed):
                self._fov_logged = True
                out.log(L.FIELD_OF_VIEW, rr.LineStrips3D([field_of_view(self.camera, view_depth(placed))], colors=[(120, 120, 120)], radii=-1.0), static=True)
            if framing and len(placed):  # the views open on where the first frames' people stand
                self._framing_points.append(placed)
                if len(self._framing_points) >= FRAMING_FRAMES:
                    file.frame_views(np.concatenate(self._framing_points), pose)
        if dets is not None:
            ok = np.isfinite(dets).all(axis=1)
            out.add(L.FEET_3D, rr.Points3D, int(ok.sum()), positions=dets[ok])
            if record.detection_point_covariances is not None:
                left = record.unmatched_det_indices[ok[record.unmatched_det_indices]]
                if record.stages:  # ... of those some stage weighed (not the boxes below every score threshold)
                    left = left[among(left, np.concatenate([st.det_indices for st in record.stages]))]
                h, q = ellipsoid_axes(record.detection_point_covariances[left], self.confidence)
                out.add(L.DETECTION_NOISE_3D, rr.Ellipsoids3D, len(left), centers=dets[left], half_sizes=h, quaternions=q)
        gates, pids = record.gate_covariances, record.predicted_ids
        if gates is not None and record.predicted_points is not None and len(pids):
            # those of the tracks left unmatched or matched only by a recovery stage (low score, last seen), and of the
            # tracks in the events on screen (the track an ID switch left was often matched elsewhere, its gate
            # refusing its person's detection); a track its own stage took at once needs none drawn
            names = [st.name for st in record.stages]
            at_once = [k for k, n in enumerate(names) if n in ("confirmed", "tentative")]
            shown = ~among(pids, record.matched_track_ids[among(record.matched_stage, at_once)])
            shown |= among(pids, [t for e in recent for t in (e.track, e.old_track)])
            ok = shown & np.isfinite(gates).all(axis=(1, 2)) & np.isfinite(record.predicted_points).all(axis=1)
            h, q = ellipsoid_axes(gates[ok], 0.5)
            faint = np.column_stack([colours_array([track_colour(t) for t in pids[ok].tolist()]), np.full(int(ok.sum()), 150, np.uint8)])
            out.add(L.GATES_3D, rr.Ellipsoids3D, int(ok.sum()), centers=record.predicted_points[ok], half_sizes=h / chi_scale(0.5, 3),
                    quaternions=q, colors=faint)

    def close(self, pose: np.ndarray | None) -> None:
        """A run shorter than the framing frames is framed on what it saw."""
        if self.shares and not self.out.file.framed and self._framing_points:
            self.out.file.frame_views(np.concatenate(self._framing_points), pose)
