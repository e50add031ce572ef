"""Learned relative depth (MiDaS / Depth-Anything style ONNX), made metric and steady.

Such networks output relative *inverse* depth known only up to an affine map, and that map
drifts from frame to frame: the seed's main failure. Each frame we fit ``disparity = a / Z + b``
afresh to the geometry depth of the detections and invert, which removes the drift; what noise
is left is smoothed over time per person by the tracker's filter. Smoothing ``(a, b)`` itself
(``smoothing > 0``) suits only networks whose affine is steady across frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import onnxruntime as ort

from ..detectors import session_options
from ..descriptors import DescriptorConfig, depth_range
from ..sources.frames import PICTURES, Frame, FrameNeeds
from .estimate import DepthError, DepthEstimate, camera_pose

#: MiDaS preprocessing: RGB/255 normalised with ImageNet statistics.
_MEAN = np.array([0.485, 0.456, 0.406], np.float32)
_STD = np.array([0.229, 0.224, 0.225], np.float32)


@dataclass
class DisparityAlignment:
    """Per-frame least-squares fit of ``disparity ~ a / Z + b``, exponentially smoothed."""

    smoothing: float = 0.0  #: weight of the previous frames' fit (0: a fresh fit every frame)
    a: float = float("nan")
    b: float = float("nan")
    #: share of the sampled disparity's variation the last fit explained (R², NaN: fewer than 4 points);
    #: a fit with ``a <= 0`` (disparity growing with distance) counts as 0
    explained: float = float("nan")

    def update(self, disparity: np.ndarray, z_reference: np.ndarray) -> None:
        self.explained = float("nan")
        ok = np.isfinite(disparity) & np.isfinite(z_reference) & (z_reference > 0)
        if ok.sum() < 2 or np.ptp(1.0 / z_reference[ok]) < 1e-6:
            return
        A = np.column_stack([1.0 / z_reference[ok], np.ones(ok.sum())])
        a, b = np.linalg.lstsq(A, disparity[ok], rcond=None)[0]
        if ok.sum() >= 4:
            spread = float(np.sum((disparity[ok] - disparity[ok].mean()) ** 2))
            residual = float(np.sum((A @ [a, b] - disparity[ok]) ** 2))
            self.explained = 0.0 if a <= 0 or spread <= 0 else max(0.0, 1.0 - residual / spread)
        if a <= 0:
            return
        if np.isfinite(self.a):
            s = self.smoothing
            a, b = s * self.a + (1 - s) * a, s * self.b + (1 - s) * b
        self.a, self.b = float(a), float(b)

    @property
    def ready(self) -> bool:
        return np.isfinite(self.a)

    def metric(self, disparity: np.ndarray) -> np.ndarray:
        """Metric depth from disparity (0 where the fit says the point is at or beyond infinity)."""
        denom = disparity - self.b
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(denom > 1e-6, self.a / denom, 0.0)
        return np.clip(z, 0, 200).astype(np.float32)


#: A model is refused once this many frames were fitted and their median R² is below ``MIN_EXPLAINED``.
CHECK_FRAMES = 30
MIN_EXPLAINED = 0.2


class ModelDepth:
    """``model:PATH.onnx``: one image input ``[1, 3, H, W]``, one relative inverse depth output of the
    input's size (``[1, H, W]``, ``[1, 1, H, W]`` or ``[H, W]``).

    Both are checked on load by running the model once; while tracking, a model whose output does
    not follow the geometry depth (median R² of the per-frame fit below ``MIN_EXPLAINED`` over the
    first ``CHECK_FRAMES`` fitted frames) is refused: a wrong file must not give a recording of noise.
    """

    name = "model"
    noise_relative = 0.10
    position = "camera"

    def __init__(self, path: Path, reference, config: DescriptorConfig = DescriptorConfig(), input_size: int = 384) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise DepthError(f"{self.path}: no such depth model")
        try:
            self.session = ort.InferenceSession(str(self.path), session_options(), providers=["CPUExecutionProvider"])
        except Exception as exc:
            raise DepthError(f"{self.path}: not a loadable ONNX model ({str(exc).splitlines()[0][:120]})") from None
        inp, out = self.session.get_inputs(), self.session.get_outputs()
        if len(inp) != 1 or len(inp[0].shape) != 4 or inp[0].shape[1] not in (3, "3"):
            raise DepthError(f"{self.path}: not a depth model: expected one image input [1, 3, H, W], got {[i.shape for i in inp]}")
        h, w = inp[0].shape[2], inp[0].shape[3]
        self.input_hw = (h if isinstance(h, int) else input_size, w if isinstance(w, int) else input_size)
        self.input_name = inp[0].name
        try:
            got = [np.shape(o) for o in self.session.run(None, {self.input_name: np.zeros((1, 3, *self.input_hw), np.float32)})]
        except Exception as exc:
            raise DepthError(f"{self.path}: the model does not run on a {self.input_hw[1]}x{self.input_hw[0]} image ({str(exc).splitlines()[0][:120]})") from None
        if len(out) != 1 or tuple(got[0][-2:]) != self.input_hw or any(d != 1 for d in got[0][:-2]):
            raise DepthError(f"{self.path}: not a depth model: expected one map of the input's size [1, {self.input_hw[0]}, {self.input_hw[1]}] out, got {len(out)} output(s) {[list(g) for g in got]}")
        self.reference = reference
        self.config = config
        self.alignment = DisparityAlignment()
        self._explained: list[float] = []  # per fitted frame, until the check has been made

    def disparity(self, image: np.ndarray) -> np.ndarray:
        """The network's relative inverse depth, resized to the image."""
        h, w = image.shape[:2]
        x = cv2.resize(image, (self.input_hw[1], self.input_hw[0])).astype(np.float32) / 255.0
        x = ((x - _MEAN) / _STD).transpose(2, 0, 1)[None]
        out = np.asarray(self.session.run(None, {self.input_name: x})[0], np.float32)
        out = out.reshape(out.shape[-2], out.shape[-1])
        return cv2.resize(out, (w, h), interpolation=cv2.INTER_LINEAR)

    @property
    def needs(self) -> FrameNeeds:
        """The picture, and what its reference depth reads."""
        return PICTURES | self.reference.needs

    def estimate(self, frame: Frame, dets: np.ndarray):
        if frame.image is None:
            raise DepthError(f"frame {frame.index}: model depth needs the video frame")
        disp = self.disparity(frame.image)
        ref = self.reference.estimate(frame, dets).z_range.mean(axis=1)
        sampled = np.array([np.mean(depth_range(disp, b, self.config)) for b in dets[:, :4]])
        self.alignment.update(sampled, ref)
        self._check_fit(frame.index)
        camera = self._camera(frame)
        if not self.alignment.ready:
            return DepthEstimate(np.column_stack([ref, ref]) + [-0.2, 0.2], camera=camera)
        metric = self.alignment.metric(disp)
        z = np.array([depth_range(metric, b, self.config) for b in dets[:, :4]]).reshape(-1, 2)
        bad = ~np.isfinite(z).all(axis=1)
        z[bad] = np.column_stack([ref, ref])[bad] + [-0.2, 0.2]
        return DepthEstimate(z, metric, camera=camera)

    def _check_fit(self, frame_index: int) -> None:
        """Refuse a model whose output does not follow depth, once enough frames were fitted."""
        if len(self._explained) >= CHECK_FRAMES or not np.isfinite(self.alignment.explained):
            return
        self._explained.append(self.alignment.explained)
        if len(self._explained) == CHECK_FRAMES:
            median = float(np.median(self._explained))
            if median < MIN_EXPLAINED:
                raise DepthError(
                    f"{self.path}: frame {frame_index}: its output does not follow depth (the fit disparity = a/Z + b to the "
                    f"geometry depth explains {median:.0%} of it over {CHECK_FRAMES} frames, needs {MIN_EXPLAINED:.0%}): not a relative depth model?"
                )

    def _camera(self, frame: Frame):
        """The sequence's camera, calibrated or nominal (``SequenceInfo.placing_camera``), as for depth maps: the
        camera the recording draws with. (It was the ground-plane fit's, and nothing until the fit was ready: the
        tracker then fell back on its own f = 1000 camera, and each track's ellipsoid sat beside its box.)"""
        return camera_pose(self.reference.info.placing_camera(), frame)
