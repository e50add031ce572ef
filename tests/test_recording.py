"""A real run written by the real Rerun SDK, read back with RrdReader and checked against the tracker."""

from dataclasses import dataclass, field
import numpy as np
import pytest
from rerun.chunk import RrdReader

from sort3d_viz.pipeline import run_tracker
from sort3d_viz.recording import RecordingSink
from sort3d_viz.recording import layout as L
from sort3d_viz.recording.geometry import covariance_ellipsoids
from sort3d_viz.recording.readback import component_by_frame, component_rows, entity_paths
from sort3d_viz.synthetic import SyntheticSource
from tracker import make_tracker


@dataclass
class Keep:
    """Keeps every record so the test can compare the file with what was decided."""

    records: dict = field(default_factory=dict)

    def on_frame(self, frame, descriptors, record):
        self.records[frame.index] = record

    def close(self):
        pass


@pytest.fixture(scope="module")
def crossing_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "crossing-depth.rrd"
    src = SyntheticSource("crossing")
    keep = Keep()
    run_tracker(src, make_tracker("depth"), [RecordingSink(path, src.info, "depth"), keep])
    return path, keep.records, src.info.camera


def test_recording_has_one_recording_and_an_embedded_blueprint(crossing_run):
    path, _, _ = crossing_run
    reader = RrdReader(path)
    assert len(reader.recordings()) == 1
    assert len(reader.blueprints()) == 1
    paths = entity_paths(path)
    for entity in (L.RGB, L.DEPTH, L.TRACKS_2D, L.COVARIANCE_3D, L.PREDICTIONS_3D, L.MATCHES_3D, L.COST_TABLE, L.LIFECYCLE, L.EVENTS, L.EVENT_LIST, L.MARKERS_2D, L.TRUTH_2D, L.TRUTH_3D):
        assert "/" + entity in paths


def test_ellipsoids_match_the_covariance_of_that_frame(crossing_run):
    path, records, camera = crossing_run
    halves = component_by_frame(path, L.COVARIANCE_3D, "Ellipsoids3D:half_sizes")
    centres = component_by_frame(path, L.COVARIANCE_3D, "Ellipsoids3D:centers")
    labels = component_by_frame(path, L.COVARIANCE_3D, "Ellipsoids3D:labels")
    checked = 0
    for k in (20, 45, 70):
        rec = records[k]
        ax = list(rec.position_axes)
        c, h, _ = covariance_ellipsoids(camera, rec.predicted_means[:, ax], rec.predicted_covariances[:, ax][:, :, ax], 0.95)
        assert labels[k] == [f"pred #{i}" for i in rec.predicted_ids]
        np.testing.assert_allclose(np.array(halves[k]), h, rtol=1e-5)
        np.testing.assert_allclose(np.array(centres[k]), c, rtol=1e-5, atol=1e-5)
        checked += len(rec.predicted_ids)
    assert checked >= 3


def test_tracks_in_the_file_are_the_tracks_reported_and_dead_ones_disappear(crossing_run):
    path, records, _ = crossing_run
    labels = component_by_frame(path, L.TRACKS_2D, "Boxes2D:labels")
    for k, rec in records.items():
        assert labels.get(k, []) == [f"#{i}" for i in rec.output_ids], f"frame {k}"
    # A track deleted in frame k has no prediction logged after it.
    pred_labels = component_by_frame(path, L.PREDICTIONS_2D, "Boxes2D:labels")
    died = [(k, d.track_id) for k, r in records.items() for d in r.deaths]
    assert died
    for k, tid in died:
        later = [f for f in pred_labels if f > k]
        assert all(f"pred #{tid}" not in pred_labels[f] for f in later)


def test_cost_table_marks_the_chosen_pairs(crossing_run):
    path, records, _ = crossing_run
    tables = component_by_frame(path, L.COST_TABLE, "TextDocument:text")
    k = next(k for k, r in records.items() if len(r.matched_track_ids) >= 2)
    text = tables[k][0]
    rec = records[k]
    marked = 0
    for tid, det in zip(rec.matched_track_ids, rec.matched_det_indices):
        row = next(line for line in text.splitlines() if line.startswith(f"| #{tid} |"))
        cells = [c.strip() for c in row.strip("|").split("|")][1:]
        stage = rec.stages[0]
        col = list(stage.det_indices).index(det)
        if tid in stage.matched_track_ids:
            assert cells[col].startswith("**") and "✓" in cells[col]
            marked += 1
    assert marked >= 1


def test_lifecycle_log_has_every_birth_and_death(crossing_run):
    path, records, _ = crossing_run
    lines = [text for _, value in component_rows(path, L.LIFECYCLE, "TextLog:text") for text in value]
    births = sum(len(r.births) for r in records.values())
    deaths = sum(len(r.deaths) for r in records.values())
    assert sum("born" in t for t in lines) == births
    assert sum("deleted" in t for t in lines) == deaths


class Interrupted:
    """A real synthetic source whose user hits Ctrl-C after ``stop`` frames."""

    def __init__(self, stop):
        self.inner = SyntheticSource("crossing")
        self.info = self.inner.info
        self.stop = stop

    def frames(self):
        for f in self.inner.frames():
            if f.index > self.stop:
                raise KeyboardInterrupt
            yield f


def test_an_interrupted_run_leaves_a_readable_recording(tmp_path):
    path = tmp_path / "cut.rrd"
    src = Interrupted(12)
    with pytest.raises(KeyboardInterrupt):
        run_tracker(src, make_tracker("depth"), [RecordingSink(path, src.info, "depth")])
    frames = component_by_frame(path, L.TRACKS_2D, "Boxes2D:labels")
    assert max(frames) == 12
