"""The pipeline's front end run a frame ahead in a second thread: same decisions, same errors, same endings."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sort3d_viz.pipeline import DetectionError, run_tracker
from sort3d_viz.recording import RecordingOptions, RecordingSink
from sort3d_viz.results_writer import ResultsWriter
from sort3d_viz.runner import plan
from sort3d_viz.sources.frames import EVERYTHING, FrameNeeds, Offers
from sort3d_viz.sources.motchallenge import MOTSequence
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

    def frames(self, needs=EVERYTHING):
        for f in self.inner.frames(needs):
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


class Asked:
    """A real MOTChallenge sequence that remembers what each run asked its frames for."""

    def __init__(self, folder) -> None:
        self.inner = MOTSequence(folder)
        self.info, self.asked = self.inner.info, []

    @property
    def offers(self) -> Offers:
        return self.inner.offers

    def frames(self, needs=EVERYTHING):
        self.asked.append(needs)
        return self.inner.frames(needs)


def _results(source, tracker: str, depth: str, path, sinks=()) -> str:
    p = plan(source, tracker, {}, depth=depth)
    run_tracker(source, p.tracker, [ResultsWriter(path), *sinks], p.depth, p.detector)
    return path.read_text()


@pytest.mark.parametrize("tracker, depth", [("depth", "geometry"), ("depth", "sensor"), ("sort2d", "none")])
def test_a_run_reads_only_what_it_uses_and_decides_the_same(scene_folder, tmp_path, tracker, depth):
    """A sequence with frames, depth maps and gmc.txt: a run that writes results only reads no JPEG (and no
    depth map unless its depth is the map), and its rows are those of a run handed every frame whole."""
    seq = Asked(scene_folder("panning", tmp_path / "panning"))
    lean = _results(seq, tracker, depth, tmp_path / "lean.txt")
    assert seq.asked == [FrameNeeds(images=False, depth=depth == "sensor")]
    whole = _results(seq, tracker, depth, tmp_path / "whole.txt", [CallSink(lambda *a: None)])
    assert seq.asked[1] == EVERYTHING and lean == whole and lean.count("\n") > 100
    frame = next(iter(seq.inner.frames(FrameNeeds(images=False, depth=False))))
    assert frame.image is None and frame.image_jpeg is None and frame.depth is None and len(frame.detections)


def test_images_are_read_for_the_image_motion_a_sequence_does_not_give(scene_folder, tmp_path):
    seq = scene_folder("panning", tmp_path / "panning")
    (seq / "gmc.txt").unlink()
    src = Asked(seq)
    _results(src, "sort2d", "none", tmp_path / "r.txt")
    assert src.asked == [FrameNeeds(images=True, depth=False)]
    recorded = Asked(scene_folder("panning", tmp_path / "with-gmc"))
    p = plan(recorded, "depth", {}, depth="geometry")
    options = RecordingOptions(log_images=False, log_depth=True)
    run_tracker(recorded, p.tracker, [RecordingSink(tmp_path / "r.rrd", recorded.info, "depth", options)], p.depth, p.detector)
    assert recorded.asked == [FrameNeeds(images=False, depth=True)]  # a recording of depth maps without the frames


def test_a_sweep_job_skips_the_event_analysis_and_writes_the_same_rows(scene_folder, tmp_path):
    """A job whose rows TrackEval scores afterwards leaves the per-frame event analysis out: the same rows,
    no analysis in its summary; a recorded job keeps it for the recording's events."""
    from sort3d_viz.bench import Job, Variant, run_job

    seq = scene_folder("crowd", tmp_path / "crowd")
    analysed = _results(MOTSequence(seq), "depth", "auto", tmp_path / "analysed.txt")
    job = Job("mot", str(seq), "", Variant("depth"), "auto", str(tmp_path / "job.txt"))
    done = run_job(job)
    assert done.error == "" and done.summary.analysis is None and done.summary.id_switches is None
    assert done.results == analysed and analysed.count("\n") > 100
    recorded = run_job(dataclasses.replace(job, out=str(tmp_path / "rec.txt"), recording=str(tmp_path / "rec.rrd")))
    assert recorded.summary.analysis is not None and recorded.summary.id_switches is not None
    assert recorded.results == analysed
