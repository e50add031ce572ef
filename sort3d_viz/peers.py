"""Trackers people already use, run on the same detections as ours: roboflow ``trackers`` (extra ``[peers]``).

Each peer sits behind the same ``step`` as our trackers and returns a ``StepRecord`` of what it
reported (ids, boxes, scores, the detection each id took) and the box it predicted for each
confirmed track before associating, so a run, a bench or a recording treats it as one more lane
and shows where a peer expected a person the detector missed. Peers are built with their constructor defaults and the sequence's frame rate;
only the tracks they confirm (an id other than -1) are reported. BoT-SORT gets no frames, so it
runs without camera-motion compensation, as in ``../shared/peers.md``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tracker.boxes import IMAGE_BOX
from tracker import StepRecord
from tracker.record import reported_record
from tracker.view import View

from .errors import UserError

#: lane name -> roboflow class name
PEERS = {"rf-sort": "SORTTracker", "rf-bytetrack": "ByteTrackTracker", "rf-ocsort": "OCSORTTracker", "rf-botsort": "BoTSORTTracker"}
#: the names people know them by (``-t bytetrack,ocsort,botsort``) -> lane name
PEER_ALIASES = {"bytetrack": "rf-bytetrack", "ocsort": "rf-ocsort", "botsort": "rf-botsort"}


class PeerError(UserError):
    """A peer tracker that cannot run here (the extra is not installed)."""


def available() -> bool:
    """Whether the ``[peers]`` extra (roboflow ``trackers``) is installed."""
    try:
        import supervision  # noqa: F401
        import trackers  # noqa: F401
    except ImportError:
        return False
    return True


def peer_name(name: str) -> str | None:
    """The lane name of a peer given by either of its names (``bytetrack`` or ``rf-bytetrack``); None: not a peer."""
    name = PEER_ALIASES.get(name, name)
    return name if name in PEERS else None


def _empty(shape: tuple[int, ...] = (0,), dtype: Any = float) -> np.ndarray:
    return np.empty(shape, dtype)


class PeerTracker:
    """A roboflow tracker behind our ``step``: descriptors in, a ``StepRecord`` of its output back."""

    def __init__(self, name: str, frame_rate: float = 30.0, predictions: bool = True) -> None:
        if peer_name(name) is None:
            raise PeerError(f"unknown peer tracker {name!r}; choose from {', '.join(PEERS)}")
        name = peer_name(name)
        if not available():
            raise PeerError(f"{name} needs roboflow trackers: pip install 'sort3d-viz[peers]'")
        import trackers

        self.name = name
        self._impl = getattr(trackers, PEERS[name])(frame_rate=frame_rate)
        self.frame_count = 0
        self._priors: list[tuple[int, np.ndarray]] = []
        if predictions:
            self._watch_predictions()

    def _watch_predictions(self) -> None:
        """Keep each confirmed track's predicted box of the frame, as the library computes it before associating.

        roboflow's trackers predict every tracklet in ``_predict_tracklets`` (2.6); where a version has
        no such step the lane simply shows no predictions.
        """
        impl = self._impl
        predict = getattr(impl, "_predict_tracklets", None)
        if predict is None:
            return

        def predict_and_keep(tracklets: list, timing: Any) -> None:
            predict(tracklets, timing)
            self._priors = [(int(t.tracker_id) + 1, np.asarray(t.get_state_bbox(), float).reshape(4)) for t in tracklets if t.tracker_id >= 0]

        impl._predict_tracklets = predict_and_keep

    def step(self, dets: np.ndarray, frame: int | None = None, view: View | None = None) -> StepRecord:
        """Hand this frame's detections to the peer; its confirmed tracks come back as the record's output."""
        import supervision as sv

        self.frame_count += 1
        frame = self.frame_count if frame is None else frame
        self._priors = []
        dets = np.asarray(dets, float).reshape(-1, 7)
        found = self._impl.update(sv.Detections(xyxy=dets[:, IMAGE_BOX].copy(), confidence=dets[:, 6].copy(), data={"row": np.arange(len(dets))}))
        ids = np.asarray(found.tracker_id if found.tracker_id is not None else np.full(len(found), -1), np.int64)
        keep = ids >= 0
        rows = np.asarray(found.data["row"], np.int64)[keep] if len(found) else _empty(dtype=np.int64)
        out_ids = ids[keep] + 1  # roboflow numbers from 0; MOTChallenge ids start at 1
        boxes = np.full((len(rows), 6), np.nan)
        boxes[:, IMAGE_BOX] = found.xyxy[keep] if len(found) else _empty((0, 4))
        boxes[:, [2, 5]] = dets[rows][:, [2, 5]]
        pred_ids = np.array([i for i, _ in self._priors], np.int64)
        pred_boxes = np.full((len(pred_ids), 6), np.nan)
        if len(pred_ids):
            pred_boxes[:, IMAGE_BOX] = np.stack([b for _, b in self._priors])
        # A peer tells what it reports and predicts, not its births or deaths.
        return reported_record(frame, len(dets), out_ids, boxes, dets[rows, 6] if len(rows) else _empty(), rows,
                               predicted_ids=pred_ids, predicted_boxes=pred_boxes)
