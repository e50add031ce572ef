"""Depth sources: ground-plane geometry, depth maps with bad values, and learned depth made steady."""

import numpy as np
import pytest

from sort3d_viz.depth import DepthError, GeometryDepth, MapDepth, make_depth_source
from sort3d_viz.depth.geometry import GroundPlaneFit, calibrated_foot_depth
from sort3d_viz.depth.model import DisparityAlignment
from sort3d_viz.sources.frames import Frame, SequenceInfo
from sort3d_viz.sources.synthetic import SyntheticSource


def _frames(name="crowd"):
    src = SyntheticSource(name)
    return src, list(src.frames())


def test_self_calibration_recovers_the_horizon_and_camera_height():
    src, frames = _frames()
    cam = src.info.camera
    fit = GroundPlaneFit(focal=cam.fy, person_height=1.72)  # the crowd's mean height
    for f in frames[:60]:
        fit.add(f.detections[f.detections[:, 4] > 0.8, :4])
    # Horizon of a camera pitched down by p: cy - f tan(p); it stood 2.0 m above the ground.
    horizon = cam.cy - cam.fy * np.tan(np.radians(6.0))
    assert abs(fit.horizon - horizon) < 10
    assert abs(fit.camera_height - 2.0) < 0.25


def test_calibrated_ground_depth_is_the_exact_depth_at_the_feet():
    src, frames = _frames("crossing")
    f = frames[5]
    z = calibrated_foot_depth(src.info.camera, f.truth.boxes)
    # Feet stand on the ground at the walker's position: compare with the body centre's depth.
    assert np.allclose(z, f.truth.centres_cam[:, 2], rtol=0.05)


def test_geometry_depth_without_calibration_tracks_true_depth():
    src, frames = _frames()
    info = SequenceInfo("nocal", 10.0, 768, 576, len(frames))  # no camera: self-calibrate
    source = GeometryDepth(info, focal=src.info.camera.fy)
    errors = []
    for f in frames:
        est = source.estimate(f, np.column_stack([f.truth.boxes, np.ones(len(f.truth.ids))]))
        if f.index > 30 and len(f.truth.ids):
            vis = f.truth.visibility > 0.9
            errors += list(np.abs(est.z_range.mean(axis=1)[vis] / f.truth.centres_cam[vis, 2] - 1))
    assert np.median(errors) < 0.1


def test_nan_or_zero_depth_is_an_error_naming_the_frame():
    depth = np.full((50, 50), np.nan, np.float32)
    frame = Frame(index=12, detections=np.array([[10, 10, 20, 40, 0.9]]), depth=depth)
    with pytest.raises(DepthError, match="frame 12.*detection 0"):
        MapDepth("sensor").estimate(frame, frame.detections)
    frame = Frame(index=13, detections=np.array([[10, 10, 20, 40, 0.9]]), depth=np.zeros((50, 50), np.float32))
    with pytest.raises(DepthError, match="frame 13"):
        MapDepth("sensor").estimate(frame, frame.detections)
    with pytest.raises(DepthError, match="frame 14.*no depth map"):
        MapDepth("sensor").estimate(Frame(index=14, detections=frame.detections), frame.detections)


def test_alignment_removes_the_frame_to_frame_jumps_of_relative_depth():
    """Relative inverse depth with a new random affine each frame (what MiDaS gives) becomes steady metres."""
    rng = np.random.default_rng(0)
    _, frames = _frames("crowd")
    align = DisparityAlignment()
    raw, aligned, truth = [], [], []
    span = frames[60:110]
    person = min(set.intersection(*(set(f.truth.ids.tolist()) for f in span)))
    for f in span:
        a, b = rng.uniform(0.5, 2.0), rng.uniform(-0.05, 0.05)
        z_people = f.truth.centres_cam[:, 2]
        disparity = a / z_people + b
        ref = z_people * (1 + rng.normal(0, 0.1, len(z_people)))  # noisy geometry depth
        align.update(disparity, ref)
        i = int(np.flatnonzero(f.truth.ids == person)[0])
        raw.append(1.0 / disparity[i])
        aligned.append(float(align.metric(np.array([disparity[i]]))[0]))
        truth.append(z_people[i])
    raw_err, aligned_err = np.array(raw) / truth - 1, np.array(aligned) / truth - 1
    jumps_raw, jumps_aligned = np.abs(np.diff(raw_err)).mean(), np.abs(np.diff(aligned_err)).mean()
    assert jumps_aligned < jumps_raw / 5
    assert np.abs(aligned_err).mean() < 0.1


def test_model_depth_runs_a_midas_style_onnx(tmp_path):
    pytest.importorskip("onnx", reason="building test graphs needs the onnx package")
    from .onnx_graphs import row_ramp

    src, frames = _frames("crossing")
    source = make_depth_source(f"model:{row_ramp(tmp_path / 'midas.onnx')}", src.info)
    for f in frames[:40]:
        est = source.estimate(f, f.detections)
        assert est.z_range.shape == (len(f.detections), 2)
        assert np.isfinite(est.z_range).all()
    assert est.depth_map is not None and est.depth_map.shape == (576, 768)
    with pytest.raises(DepthError, match="nothing.onnx"):
        make_depth_source("model:nothing.onnx", src.info)


def test_a_person_detector_is_refused_as_a_depth_model():
    from sort3d_viz.detectors import NANODET_PATH

    src = SyntheticSource("crossing")
    with pytest.raises(DepthError, match=r"nanodet.onnx: not a depth model: expected one map of the input's size"):
        make_depth_source(f"model:{NANODET_PATH}", src.info)


def test_a_model_whose_output_does_not_follow_depth_is_refused_while_tracking(tmp_path):
    pytest.importorskip("onnx", reason="building test graphs needs the onnx package")
    from .onnx_graphs import midas_like, row_ramp

    src, frames = _frames("crowd")
    brightness = make_depth_source(f"model:{midas_like(tmp_path / 'bright.onnx')}", src.info)  # right shapes, not depth
    with pytest.raises(DepthError, match="does not follow depth"):
        for f in frames:
            brightness.estimate(f, f.detections)
    ramp = make_depth_source(f"model:{row_ramp(tmp_path / 'ramp.onnx')}", src.info)  # crude but depth-like: kept
    for f in frames:
        ramp.estimate(f, f.detections)
    assert ramp.alignment.ready


def test_the_running_ground_fit_stays_with_a_fit_from_scratch_of_the_same_points():
    """Past ``SETTLED_POINTS`` each frame carries the last fit on by one reweighting pass instead of five from
    scratch: on a real sequence's boxes it stays within a pixel of the horizon a fresh fit of the window finds."""
    from sort3d_viz.depth.geometry import SETTLED_POINTS

    src, frames = _frames("crowd")
    running = GroundPlaneFit(focal=src.info.camera.fy, max_points=1500)
    carried = 0
    for f in frames * 8:  # the scene again and again: the window slides past its first points
        boxes = f.detections[f.detections[:, 4] > 0.5, :4]
        running.add(boxes)
        if running.count >= SETTLED_POINTS:
            carried += 1
            window = np.concatenate(running._rows)
            fresh = GroundPlaneFit(focal=src.info.camera.fy, max_points=1500)
            fresh.add(np.column_stack([np.zeros(len(window)), window[:, 0] - window[:, 1], np.zeros(len(window)), window[:, 0]]))
            assert abs(running.horizon - fresh.horizon) < 1.0
            assert abs(running.slope / fresh.slope - 1) < 0.01
    assert carried > 100
