"""Tiny ONNX graphs with the signatures of real models, built with the onnx helper for tests."""

from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper


def _save(graph, path: Path) -> Path:
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def yolov8_like(path: Path, predictions: np.ndarray, size: int = 64) -> Path:
    """Input ``images [1, 3, size, size]``; output ``[1, 4 + C, N]`` = ``predictions`` (+ 0 x the input)."""
    const = numpy_helper.from_array(predictions.astype(np.float32)[None], "pred")
    nodes = [
        helper.make_node("ReduceMean", ["images"], ["m"], keepdims=0),
        helper.make_node("Mul", ["m", "zero"], ["z"]),
        helper.make_node("Add", ["pred", "z"], ["output0"]),
    ]
    graph = helper.make_graph(
        nodes, "yolo", [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, predictions.shape[0], predictions.shape[1]])],
        initializer=[const, numpy_helper.from_array(np.zeros((), np.float32), "zero")],
    )
    return _save(graph, path)


def midas_like(path: Path, size: int = 32) -> Path:
    """Input ``[1, 3, size, size]``; output ``[1, size, size]``: a positive 'disparity' from brightness."""
    nodes = [
        helper.make_node("ReduceMean", ["image"], ["m"], axes=[1], keepdims=0),
        helper.make_node("Abs", ["m"], ["a"]),
        helper.make_node("Add", ["a", "one"], ["disparity"]),
    ]
    graph = helper.make_graph(
        nodes, "midas", [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("disparity", TensorProto.FLOAT, [1, size, size])],
        initializer=[numpy_helper.from_array(np.ones((), np.float32), "one")],
    )
    return _save(graph, path)


def row_ramp(path: Path, size: int = 32) -> Path:
    """Input ``[1, 3, size, size]``; output ``[1, size, size]``: disparity growing down the image.

    For people standing on a ground plane seen from above the horizon, inverse depth grows with
    the image row, so this is a crude but geometry-consistent relative depth network.
    """
    ramp = np.repeat(np.linspace(0.0, 1.0, size, dtype=np.float32)[:, None], size, axis=1)[None]
    nodes = [
        helper.make_node("ReduceMean", ["image"], ["m"], keepdims=0),
        helper.make_node("Mul", ["m", "zero"], ["z"]),
        helper.make_node("Add", ["ramp", "z"], ["disparity"]),
    ]
    graph = helper.make_graph(
        nodes, "ramp", [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("disparity", TensorProto.FLOAT, [1, size, size])],
        initializer=[numpy_helper.from_array(ramp, "ramp"), numpy_helper.from_array(np.zeros((), np.float32), "zero")],
    )
    return _save(graph, path)
