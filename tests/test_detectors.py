"""Detectors through onnxruntime: YOLOv8 decoding on a tiny graph, the shipped NanoDet on real frames."""

import cv2
import numpy as np
import pytest

pytest.importorskip("onnx", reason="building test graphs needs the onnx package (pip install -e '.[test]')")

from sort3d_viz.detectors import NANODET_PATH, DetectorError, NanoDetDetector, YoloV8Detector, nms  # noqa: E402
from sort3d_viz.sources.motchallenge import read_rows  # noqa: E402
from tracker.costs import iou_2d  # noqa: E402

from .onnx_graphs import midas_like, yolov8_like  # noqa: E402


def test_yolov8_decoding_letterbox_and_nms(tmp_path):
    # Three candidates in a 64x64 input: two overlapping persons (NMS keeps the better), one car.
    pred = np.zeros((84, 3), np.float32)
    pred[:4, 0] = [32, 32, 20, 40]
    pred[4, 0] = 0.9
    pred[:4, 1] = [33, 32, 20, 40]
    pred[4, 1] = 0.6
    pred[:4, 2] = [10, 10, 8, 8]
    pred[4 + 2, 2] = 0.95  # class 2 (car) only
    det = YoloV8Detector(yolov8_like(tmp_path / "y.onnx", pred))
    image = np.zeros((32, 64, 3), np.uint8)  # letterboxed: scale 1, 16 px padding on top and bottom
    out = det.detect(image)
    assert out.shape == (1, 5)
    np.testing.assert_allclose(out[0, :4], [22, 0, 42, 32], atol=1e-4)  # y clipped to the image
    assert out[0, 4] == pytest.approx(0.9)


def test_a_model_of_the_wrong_shape_is_refused_with_its_name(tmp_path):
    bad = yolov8_like(tmp_path / "bad.onnx", np.zeros((3, 10), np.float32))
    with pytest.raises(DetectorError, match="bad.onnx"):
        YoloV8Detector(bad)
    with pytest.raises(DetectorError, match="bad.onnx"):
        NanoDetDetector(bad)
    garbage = tmp_path / "garbage.onnx"
    garbage.write_bytes(b"not a model")
    with pytest.raises(DetectorError, match="garbage.onnx"):
        YoloV8Detector(garbage)


def test_a_depth_model_given_as_detector_is_refused_on_load(tmp_path):
    """A MiDaS-like network's [1, H, W] output has the [1, rows, columns] rank of YOLOv8's: it once loaded as a
    detector and found nobody. Its map the size of its input gives it away."""
    depth = midas_like(tmp_path / "midas.onnx", size=64)
    with pytest.raises(DetectorError, match=r"midas.onnx: its output \[1, 64, 64\] is a map the size of its input.*--depth model:"):
        YoloV8Detector(depth)


def test_nms_keeps_the_best_of_overlapping_boxes():
    boxes = np.array([[0, 0, 10, 10], [1, 1, 11, 11], [20, 20, 30, 30.0]])
    assert nms(boxes, np.array([0.5, 0.9, 0.3]), 0.5).tolist() == [1, 2]


def test_shipped_nanodet_equals_the_reference_conversion(shared):
    reference = shared("models", "human_nanodet.onnx")
    frame = cv2.imread(str(shared("data", "MOT15", "train", "PETS09-S2L1", "img1", "000100.jpg")))[:, :, ::-1].copy()
    ours, theirs = NanoDetDetector(NANODET_PATH), NanoDetDetector(reference)
    np.testing.assert_array_equal(ours.detect(frame), theirs.detect(frame))


def test_shipped_nanodet_finds_the_people_of_a_real_frame(shared):
    seq = shared("data", "MOT15", "train", "PETS09-S2L1")
    frame = cv2.imread(str(seq / "img1" / "000100.jpg"))[:, :, ::-1].copy()
    out = NanoDetDetector().detect(frame)
    gt = read_rows(seq / "gt" / "gt.txt", 6)
    g = gt[gt[:, 0] == 100]
    boxes = np.column_stack([g[:, 2], g[:, 3], g[:, 2] + g[:, 4], g[:, 3] + g[:, 5]])
    found = (iou_2d(boxes, out[:, :4]).max(axis=1) >= 0.5).sum()
    assert found >= len(boxes) - 1 and len(boxes) >= 5


def test_a_detector_with_a_giant_input_is_refused_on_load(tmp_path):
    huge = yolov8_like(tmp_path / "huge.onnx", np.zeros((84, 10), np.float32), size=50_000)
    with pytest.raises(DetectorError, match=r"input 50000x50000; a detector's input is 16 to 4096 pixels a side"):
        YoloV8Detector(huge)
