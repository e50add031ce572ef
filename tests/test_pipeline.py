"""The pipeline's front end run a frame ahead in a second thread: same decisions, same errors, same endings."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sort3d_viz.pipeline import DetectionError, run_tracker
from sort3d_viz.runner import plan
from sort3d_viz.sources.frames import Offers
from sort3d_viz.sources.synthetic import SyntheticSource

from .sinks import CallSink


class Altered:
    """A real synthetic source, its frames changed by ``edit(frame)`` and its offers by ``offers``."""

    def __init__(self, name: str, edit=lambda f: f, offers: Offers | None = None) -> None:
        self.inner = SyntheticSource(name)
        self.info, self.edit, self._offers = self.inner.info, edit, offers

    @property
    def offers(self) -> Offers:
        return self._offers or self.inner.offers

    def frames(self):
        for f in self.inner.frames():
            yield self.edit(f)


def _decisions(source, tracker: str, overlap: bool | None, detector: str = "auto"):
    p = plan(source, tracker, {}, detector=detector)
    seen = []

    def keep(frame, desc, rec):
        seen.append((frame.index, desc.round(9).tolist(), rec.output_ids.tolist(), np.nan_to_num(rec.output_boxes, nan=-1).tolist(),
                     rec.births.tolist(), [str(d) for d in rec.deaths], rec.matched_costs.tolist()))

    sink = CallSink(keep)
    summary = run_tracker(source, p.tracker, [sink], p.depth, p.detector, overlap=overlap)
    return summary, seen, sink


@pytest.mark.parametrize("scene, tracker, detector", [("crowd", "depth", "auto"), ("panning", "depth", "auto"), ("crossing", "sort2d", "nanodet")])
def test_running_ahead_changes_no_decision(scene, tracker, detector):
    """Every frame's descriptors and decisions are the same with the front end in its own thread or not."""
    ahead, a, _ = _decisions(SyntheticSource(scene), tracker, True, detector)
    inline, b, _ = _decisions(SyntheticSource(scene), tracker, False, detector)
    assert ahead.overlapped and not inline.overlapped
    assert len(a) == SyntheticSource(scene).info.length and a == b


def test_it_runs_ahead_by_default_only_when_there_are_images():
    """Decoding and detecting images leave Python's lock; without images the two threads would only take turns."""
    with_images, _, _ = _decisions(SyntheticSource("crossing"), "sort2d", None)
    assert with_images.overlapped
    blind = Offers(detections=True, images=False, depth="gt", truth=True)
    without, _, _ = _decisions(Altered("crossing", lambda f: dataclasses.replace(f, image=None), blind), "sort2d", None)
    assert not without.overlapped and without.frames == 90


@pytest.mark.parametrize("overlap", [True, False])
def test_an_error_ahead_is_raised_at_its_frame_after_the_frames_before_it(overlap):
    """The detector's frame 30 has no image: the run fails there with the frame named, frames 1..29 went to the sinks."""
    src = Altered("crossing", lambda f: dataclasses.replace(f, image=None) if f.index == 30 else f)
    indices = []
    p = plan(src, "depth", {}, detector="nanodet")
    sink = CallSink(lambda frame, desc, rec: indices.append(frame.index))
    with pytest.raises(DetectionError, match="frame 30: no image"):
        run_tracker(src, p.tracker, [sink], p.depth, p.detector, overlap=overlap)
    assert indices == list(range(1, 30)) and sink.outcome == "failed"


def test_an_interrupt_ahead_ends_the_run_as_interrupted():
    """Ctrl-C while the second thread reads frame 12 stops the run there; the sinks are told it was interrupted."""

    def stop(f):
        if f.index == 12:
            raise KeyboardInterrupt
        return f

    indices = []
    sink = CallSink(lambda frame, desc, rec: indices.append(frame.index))
    src = Altered("crossing", stop)
    p = plan(src, "depth", {})
    with pytest.raises(KeyboardInterrupt):
        run_tracker(src, p.tracker, [sink], p.depth, overlap=True)
    assert indices == list(range(1, 12)) and sink.outcome == "interrupted"
