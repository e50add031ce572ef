"""Person detectors run with onnxruntime: the shipped NanoDet, and a user's YOLOv8-format export.

A detector turns an RGB frame into ``(M, 5)`` rows ``[x1, y1, x2, y2, score]`` in image pixels.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np
import onnxruntime as ort
from scipy.special import softmax

from .errors import UserError

#: The person detector shipped in the package (produced by tools/convert_nanodet.py).
NANODET_PATH = Path(str(files("sort3d_viz") / "models" / "nanodet.onnx"))


#: a documented limit: the largest side of a detector's input (a 50,000-pixel input would need gigabytes a frame)
MAX_INPUT_SIDE = 4096


class DetectorError(UserError):
    """A model file that cannot serve as a person detector (the message names the file)."""


class Detector(Protocol):
    def detect(self, image: np.ndarray) -> np.ndarray: ...


def session_options() -> ort.SessionOptions:
    """Quiet, and with threads that sleep once a run is done: spinning, they took the CPU from the stages
    after detection (image motion 13.6 ms a frame at 1080p with it, 9.3 without)."""
    opts = ort.SessionOptions()
    opts.log_severity_level = 3
    opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
    return opts


def _session(path: Path) -> ort.InferenceSession:
    if not Path(path).is_file():
        raise DetectorError(f"{path}: no such model file")
    try:
        return ort.InferenceSession(str(path), session_options(), providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for corrupt files
        raise DetectorError(f"{path}: not a loadable ONNX model ({str(exc).splitlines()[0][:120]})") from None


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Indices of ``[x1, y1, x2, y2]`` boxes kept by greedy non-maximum suppression, best first (OpenCV's)."""
    if len(boxes) == 0:
        return np.empty(0, dtype=np.intp)
    xywh = np.column_stack([boxes[:, :2], boxes[:, 2:4] - boxes[:, :2]]).astype(np.float64)
    keep = cv2.dnn.NMSBoxes(xywh, np.asarray(scores, dtype=np.float32), 0.0, float(iou_threshold))
    return np.asarray(keep, dtype=np.intp).ravel()


def _finish(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float, width: int, height: int) -> np.ndarray:
    if len(boxes) == 0:
        return np.empty((0, 5))
    boxes[:, [0, 2]] = np.clip(boxes[:, [0, 2]], 0, width)
    boxes[:, [1, 3]] = np.clip(boxes[:, [1, 3]], 0, height)
    ok = (boxes[:, 2] - boxes[:, 0] > 1) & (boxes[:, 3] - boxes[:, 1] > 1)
    boxes, scores = boxes[ok], scores[ok]
    keep = nms(boxes, scores, iou_threshold)
    return np.column_stack([boxes[keep], scores[keep]])


class NanoDetDetector:
    """NanoDet (COCO, person = class 0) at 416x416: per stride 8/16/32 a class map and a box map.

    The box map holds, per cell, four 11-bin distributions (left, top, right, bottom); the softmax
    expectation times the stride is the distance from the cell centre to that side.
    """

    size = 416
    strides = (8, 16, 32)
    bins = 11

    def __init__(self, path: Path = NANODET_PATH, score_threshold: float = 0.35, iou_threshold: float = 0.5) -> None:
        self.path = Path(path)
        self.session = _session(self.path)
        self.score_threshold = score_threshold
        self.iou_threshold = iou_threshold
        inputs = self.session.get_inputs()
        if len(inputs) != 1 or list(inputs[0].shape)[1:] != [3, self.size, self.size]:
            raise DetectorError(f"{self.path}: expected one input [1, 3, {self.size}, {self.size}], got {[i.shape for i in inputs]}")
        self.input_name = inputs[0].name
        # Outputs come unordered; pair them by cell count (grid size) and width (80 classes / 44 box bins).
        self.outputs: dict[int, tuple[str, str]] = {}
        by_cells: dict[int, dict[int, str]] = {}
        for o in self.session.get_outputs():
            by_cells.setdefault(int(o.shape[1]), {})[int(o.shape[2])] = o.name
        for s in self.strides:
            cells = (self.size // s) ** 2
            pair = by_cells.get(cells, {})
            if 80 not in pair or 4 * self.bins not in pair:
                raise DetectorError(f"{self.path}: missing the stride-{s} class/box outputs NanoDet needs")
            self.outputs[s] = (pair[80], pair[4 * self.bins])

    def detect(self, image: np.ndarray) -> np.ndarray:
        h, w = image.shape[:2]
        x = cv2.resize(image, (self.size, self.size)).astype(np.float32).transpose(2, 0, 1)[None] / 255.0
        names = [n for s in self.strides for n in self.outputs[s]]
        out = dict(zip(names, self.session.run(names, {self.input_name: x})))
        boxes, scores = [], []
        for s in self.strides:
            cls, reg = out[self.outputs[s][0]][0], out[self.outputs[s][1]][0]
            person = cls[:, 0]
            keep = np.flatnonzero(person >= self.score_threshold)
            if keep.size == 0:
                continue
            g = self.size // s
            cx = (keep % g + 0.5) * s
            cy = (keep // g + 0.5) * s
            p = softmax(reg[keep].reshape(-1, 4, self.bins), axis=2)
            dist = (p * np.arange(self.bins)).sum(axis=2) * s
            b = np.stack([cx - dist[:, 0], cy - dist[:, 1], cx + dist[:, 2], cy + dist[:, 3]], axis=1)
            boxes.append(b * [w / self.size, h / self.size, w / self.size, h / self.size])
            scores.append(person[keep])
        if not boxes:
            return np.empty((0, 5))
        return _finish(np.concatenate(boxes), np.concatenate(scores), self.iou_threshold, w, h)


class YoloV8Detector:
    """A YOLOv8-format ONNX export: input ``[1, 3, H, W]`` RGB/255, output ``[1, 4 + classes, N]``.

    Rows 0-3 are the box centre and size in input pixels, the rest per-class scores; the image is
    letterboxed to the input size and boxes are mapped back. Class ``person_class`` (COCO: 0) is kept.
    """

    def __init__(self, path: Path, score_threshold: float = 0.35, iou_threshold: float = 0.5, person_class: int = 0, input_size: int = 640) -> None:
        self.path = Path(path)
        self.session = _session(self.path)
        self.score_threshold, self.iou_threshold, self.person_class = score_threshold, iou_threshold, person_class
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        if len(inputs) != 1 or len(inputs[0].shape) != 4 or inputs[0].shape[1] not in (3, "3"):
            raise DetectorError(f"{self.path}: expected one image input [1, 3, H, W], got {[i.shape for i in inputs]}")
        shape = outputs[0].shape
        if len(outputs) < 1 or len(shape) != 3 or not isinstance(shape[1], int) or shape[1] < 5 + person_class:
            raise DetectorError(f"{self.path}: expected a YOLOv8 output [1, 4 + classes, N] (e.g. [1, 84, 8400]), got {shape}")
        self.input_name, self.output_name = inputs[0].name, outputs[0].name
        ih, iw = inputs[0].shape[2], inputs[0].shape[3]
        if list(shape[1:]) == [ih, iw]:  # a map the size of its input: a depth (or segmentation) network
            raise DetectorError(f"{self.path}: its output {shape} is a map the size of its input, not YOLOv8 boxes "
                                "[1, 4 + classes, N]: a depth model goes in --depth model:PATH")
        self.input_h = ih if isinstance(ih, int) else input_size
        self.input_w = iw if isinstance(iw, int) else input_size
        if not (16 <= self.input_h <= MAX_INPUT_SIDE and 16 <= self.input_w <= MAX_INPUT_SIDE):
            raise DetectorError(f"{self.path}: input {self.input_w}x{self.input_h}; a detector's input is 16 to "
                                f"{MAX_INPUT_SIDE} pixels a side (YOLOv8 exports use 640)")

    def detect(self, image: np.ndarray) -> np.ndarray:
        h, w = image.shape[:2]
        scale = min(self.input_w / w, self.input_h / h)
        nw, nh = int(round(w * scale)), int(round(h * scale))
        px, py = (self.input_w - nw) // 2, (self.input_h - nh) // 2
        canvas = np.full((self.input_h, self.input_w, 3), 114, np.uint8)
        canvas[py:py + nh, px:px + nw] = cv2.resize(image, (nw, nh))
        x = canvas.astype(np.float32).transpose(2, 0, 1)[None] / 255.0
        out = self.session.run([self.output_name], {self.input_name: x})[0]
        if out.ndim != 3 or out.shape[1] < 5 + self.person_class:
            raise DetectorError(f"{self.path}: model returned {out.shape}, not [1, 4 + classes, N]")
        pred = out[0].T  # (N, 4 + classes)
        scores = pred[:, 4 + self.person_class]
        keep = scores >= self.score_threshold
        c = pred[keep, :4]
        boxes = np.column_stack([c[:, 0] - c[:, 2] / 2, c[:, 1] - c[:, 3] / 2, c[:, 0] + c[:, 2] / 2, c[:, 1] + c[:, 3] / 2])
        boxes = (boxes - [px, py, px, py]) / scale
        return _finish(boxes, scores[keep], self.iou_threshold, w, h)


def make_detector(spec: str, score_threshold: float | None = None) -> Detector:
    """``nanodet`` (shipped) or a path to a YOLOv8-format ``.onnx``."""
    kwargs = {} if score_threshold is None else {"score_threshold": score_threshold}
    if spec == "nanodet":
        return NanoDetDetector(**kwargs)
    if spec.endswith(".onnx"):
        return YoloV8Detector(Path(spec), **kwargs)
    raise DetectorError(f"unknown detector {spec!r}: use public, nanodet or a path to a YOLOv8 .onnx")
