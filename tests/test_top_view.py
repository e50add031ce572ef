"""The top view: camera metres seen from above, each prediction's gate, the framing, and what the recording holds of it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sort3d_viz import OnlineTracker
from sort3d_viz.camera import PinholeCamera
from sort3d_viz.recording import layout as L
from sort3d_viz.recording.columns import METRE_STEP
from sort3d_viz.recording.readback import component_by_frame, entity_paths
from sort3d_viz.recording.top_view import Framing, field_of_view
from sort3d_viz.sources import open_sources
from sort3d_viz.sources.motchallenge import read_rows
from tracker import costs
from tracker.boxes import IMAGE_BOX


def _det_frames(seq: Path, length: int) -> list[np.ndarray]:
    """det.txt as a detector hands it over, (N, 5) ``[x1, y1, x2, y2, score]`` per frame, for ``length`` frames."""
    d = read_rows(seq / "det" / "det.txt", 7)
    return [np.column_stack([r[:, 2], r[:, 3], r[:, 2] + r[:, 4], r[:, 3] + r[:, 5], r[:, 6]])
            for r in (d[d[:, 0] == k] for k in range(1, length + 1))]


def _records(seq: Path, frames: int, record: Path | None = None) -> list:
    """The default tracker's records over the first ``frames`` frames of a calibrated sequence, as ``run`` plans it."""
    info = open_sources(str(seq))[0].info
    gmc = seq / "gmc.txt"
    out = []
    with OnlineTracker("depth", image_size=(info.width, info.height), fps=info.fps, camera=seq / "cam_para.txt",
                       gmc=gmc if gmc.exists() else None, record=record, name=info.name) as t:
        for boxes in _det_frames(seq, frames):
            t.update(boxes)
            out.append((boxes, t.last_record))
    return out


def _above(points: np.ndarray) -> np.ndarray:
    """Camera points seen from above: (X, Z)."""
    return points[..., [0, 2]]


def test_views_open_on_the_people():
    """The framing is the middle and spread of the people placed in front of the camera; the top view's eye
    is straight above that middle (up is -y in the camera frame), the 3D view's behind and above it."""
    rng = np.random.default_rng(0)
    people = np.column_stack([rng.uniform(-4, 2, 50), rng.uniform(1.2, 1.8, 50), rng.uniform(8, 12, 50)])
    junk = np.array([[np.nan, 0, 5], [0.0, 1.5, -3.0]])  # not placed; behind the camera
    f = Framing.of(np.concatenate([people, junk]))
    assert f is not None and f.extent == pytest.approx(5.4, abs=0.4)  # x spreads 6 m, z 4 m (5th to 95th percentile)
    assert f.centre[0] == pytest.approx(-1.0, abs=0.4) and f.centre[2] == pytest.approx(10.0, abs=0.4)
    eye, target, screen_up = f.top_eye()
    assert target == f.centre and (eye[0], eye[2]) == (target[0], target[2]) and eye[1] < target[1] - f.extent
    assert screen_up == (0.0, 0.0, 1.0)  # farther is up the screen
    # in a z-up world the eye is straight above the people, the camera's line of sight to them up the screen
    forward = np.array([0.0, 0.9, -0.3])  # a camera looking along +y, pitched down
    eye, target, screen_up = f.world_top_eye(np.array([3.0, 10.0, 0.9]), forward)
    assert target == (3.0, 10.0, 0.9) and eye[:2] == target[:2] and eye[2] > target[2] + f.extent and screen_up == (0.0, 1.0, 0.0)
    eye, target = f.world_eye(np.array([3.0, 10.0, 0.9]), forward)
    assert eye[1] < target[1] and eye[2] > target[2]  # behind and above the people, as the camera sees them
    eye, target = f.scene_eye()
    assert eye[2] < target[2] and eye[1] < target[1]
    assert Framing.of(junk) is None
    with_camera = Framing.of(people, with_camera=True)  # the top view takes in the camera as well
    assert with_camera.extent > f.extent and with_camera.centre[2] < f.centre[2]
    assert Framing.of(np.array([[0.0, 1.5, 10.0]])).extent == 3.0  # one person: the least spread


def test_field_of_view_follows_the_image_edges():
    cam = PinholeCamera(fx=1000.0, fy=1000.0, cx=900.0, cy=540.0, width=1920, height=1080)
    left, apex, right = field_of_view(cam, 20.0)
    np.testing.assert_array_equal(apex, [0.0, 0.0, 0.0])
    for corner, u in ((left, 0.0), (right, 1920.0)):  # the edges are where image columns 0 and 1920 look
        assert corner[2] == 20.0 and cam.fx * corner[0] / corner[2] + cam.cx == pytest.approx(u)


STEP = METRE_STEP / 2 + 1e-5  #: how near the file's points lie to the tracker's (its millimetre grid, in float32)


def test_recording_draws_the_tracker_positions_from_above(shared, tmp_path):
    seq = shared("data", "MOT17", "yolox", "MOT17-09")
    rrd = tmp_path / "top.rrd"
    records = _records(seq, 40, rrd)
    paths = entity_paths(rrd)
    for entity in (L.FEET_3D, L.DETECTION_NOISE_3D, L.GATES_3D, L.FIELD_OF_VIEW, L.COVARIANCE_3D):
        assert "/" + entity in paths, entity
    feet = component_by_frame(rrd, L.FEET_3D, "Points3D:positions")
    gates = component_by_frame(rrd, L.GATES_3D, "Ellipsoids3D:centers")
    noise = component_by_frame(rrd, L.DETECTION_NOISE_3D, "Ellipsoids3D:centers")
    checked = 0
    for _, r in records[5:]:
        placed = np.isfinite(r.detection_points).all(axis=1)
        np.testing.assert_allclose(np.asarray(feet[r.frame], float).reshape(-1, 3), r.detection_points[placed], rtol=1e-6, atol=STEP)
        # the gates drawn are those of the tracks left unmatched or found by a recovery stage (there is no ground
        # truth here, so no events to add theirs), around their predictions
        at_once = [k for k, st in enumerate(r.stages) if st.name in ("confirmed", "tentative")]
        late = ~np.isin(r.predicted_ids, r.matched_track_ids[np.isin(r.matched_stage, at_once)])
        gated = late & np.isfinite(r.gate_covariances).all(axis=(1, 2)) & np.isfinite(r.predicted_points).all(axis=1)
        np.testing.assert_allclose(np.asarray(gates.get(r.frame, []), float).reshape(-1, 3), r.predicted_points[gated], rtol=1e-6, atol=STEP)
        left = r.unmatched_det_indices[placed[r.unmatched_det_indices]]
        left = left[np.isin(left, np.concatenate([st.det_indices for st in r.stages]))]  # those some stage weighed
        np.testing.assert_allclose(np.asarray(noise.get(r.frame, []), float).reshape(-1, 3), r.detection_points[left], rtol=1e-6, atol=STEP)
        checked += int(gated.sum() > 0)
    assert checked > 5


@pytest.mark.parametrize("parts", [("MOT17", "yolox", "MOT17-09"), ("MOT17", "yolox", "MOT17-02"), ("DanceTrack", "val", "dancetrack0073")])
def test_gate_ellipse_holds_the_detections_that_pass_the_metric_gate(parts, shared):
    """Where the metric distance decides (IoU between the stage's floor 0.2 and the 0.5 that passes any
    distance), a detection whose foot point lies inside a track's drawn gate passed and one outside did not.
    The ellipse uses the noise a detection would have at the prediction, so a detection much nearer or farther
    (with less or more noise) can disagree near the edge: pairs within 20 % of it are left out."""
    seq = shared("data", *parts)
    agree = judged = 0
    for boxes, r in _records(seq, 300):
        if r.gate_covariances is None:
            continue
        for st in r.stages:
            if st.name == "last seen" or not st.cost.size:  # that stage compares by the last seen box
                continue
            rows = np.searchsorted(r.predicted_ids, st.track_ids)
            assert (r.predicted_ids[rows] == st.track_ids).all()
            iou = costs.iou_2d(r.predicted_boxes[rows][:, IMAGE_BOX], boxes[st.det_indices, :4])
            for a, row in enumerate(rows):
                G, c = r.gate_covariances[row][np.ix_([0, 2], [0, 2])], _above(r.predicted_points[row])
                if not (np.isfinite(G).all() and np.isfinite(c).all()):
                    continue
                d = _above(r.detection_points[st.det_indices]) - c
                band = (iou[a] >= 0.2) & (iou[a] < 0.5) & np.isfinite(d).all(axis=1)
                m = np.einsum("ni,ij,nj->n", d[band], np.linalg.inv(G), d[band])
                clear = (m < 0.8) | (m > 1.25)
                judged += int(clear.sum())
                agree += int(((m <= 1.0) == st.allowed[a, band])[clear].sum())
    assert judged > 150
    assert agree / judged >= 0.9, (agree, judged)
