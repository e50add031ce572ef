"""A real run written by the real Rerun SDK, read back with RrdReader and checked against the tracker."""

import re

import numpy as np
import pytest
from rerun.chunk import RrdReader

from sort3d_viz.pipeline import run_tracker
from sort3d_viz.recording import RecordingOptions, RecordingSink
from sort3d_viz.recording import layout as L
from sort3d_viz.recording.columns import METRE_STEP, PIXEL_STEP
from sort3d_viz.recording.geometry import chi_scale, ellipsoid_axes
from sort3d_viz.recording.readback import component_by_frame, component_rows, entity_paths
from sort3d_viz.sources.frames import EVERYTHING
from sort3d_viz.sources.synthetic import SyntheticSource
from tracker import make_tracker

from .sinks import CallSink


@pytest.fixture(scope="module")
def crossing_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "crossing-depth.rrd"
    src = SyntheticSource("crossing")
    records = {}
    keep = CallSink(lambda frame, desc, record: records.__setitem__(frame.index, record))
    run_tracker(src, make_tracker("depth"), [RecordingSink(path, src.info, "depth"), keep])
    return path, records, src.info.camera


def test_recording_has_one_recording_and_an_embedded_blueprint(crossing_run):
    path, _, _ = crossing_run
    reader = RrdReader(path)
    assert len(reader.recordings()) == 1
    assert len(reader.blueprints()) == 2  # the layout, then the same framed on the first people placed
    paths = entity_paths(path)
    for entity in (L.RGB, L.DEPTH, L.TRACKS_2D, L.COVARIANCE_3D, L.PREDICTIONS_3D, L.MATCHES_3D, L.COST_TABLE, L.LIFECYCLE, L.EVENTS, L.EVENT_LIST, L.MARKERS_2D, L.TRUTH_2D, L.TRUTH_3D,
                   L.FEET_3D, L.GATES_3D, L.FIELD_OF_VIEW):
        assert "/" + entity in paths


def test_ellipsoids_match_the_covariance_of_that_frame(crossing_run):
    path, records, camera = crossing_run
    halves = component_by_frame(path, L.COVARIANCE_3D, "Ellipsoids3D:half_sizes")
    centres = component_by_frame(path, L.COVARIANCE_3D, "Ellipsoids3D:centers")
    classes = component_by_frame(path, L.COVARIANCE_3D, "Ellipsoids3D:class_ids")
    checked = 0
    for k in (20, 45, 70):
        rec = records[k]
        # The depth tracker places each track in camera metres itself; the file draws that at 95 %.
        located = np.isfinite(rec.predicted_points).all(axis=1)
        c = rec.predicted_points[located]
        h, _ = ellipsoid_axes(rec.predicted_point_covariances[located], 0.95)
        assert classes[k] == rec.predicted_ids[located].tolist()
        # drawn on the file's millimetre grid (and nowhere off it)
        np.testing.assert_allclose(np.array(halves[k]), h, rtol=1e-6, atol=METRE_STEP / 2 + 1e-6)
        np.testing.assert_allclose(np.array(centres[k]), c, rtol=1e-6, atol=METRE_STEP / 2 + 1e-6)
        on_grid = np.array(centres[k]) / METRE_STEP
        np.testing.assert_array_equal(on_grid, np.round(on_grid))
        checked += len(rec.predicted_ids)
    assert checked >= 3


def test_tracks_in_the_file_are_the_tracks_reported_and_dead_ones_disappear(crossing_run):
    path, records, _ = crossing_run
    ids = component_by_frame(path, L.TRACKS_2D, "Boxes2D:class_ids")  # labelled "#id" by the annotation context
    for k, rec in records.items():
        assert ids.get(k, []) == rec.output_ids.tolist(), f"frame {k}"
    # A track deleted in frame k has no prediction logged after it.
    pred_ids = component_by_frame(path, L.PREDICTIONS_2D, "Boxes2D:class_ids")
    assert pred_ids[30] == records[30].predicted_ids.tolist()
    died = [(k, d.track_id) for k, r in records.items() for d in r.deaths]
    assert died
    for k, tid in died:
        later = [f for f in pred_ids if f > k]
        assert all(tid not in pred_ids[f] for f in later)


def test_track_colours_and_labels_come_from_one_annotation_context(crossing_run):
    path, records, _ = crossing_run
    from sort3d_viz.recording import track_colour

    rows = component_rows(path, L.WORLD, "AnnotationContext:context")
    assert rows, "no annotation context"
    context = rows[-1][1][0]  # one context (static), a list of class descriptions
    seen = {int(t) for r in records.values() for t in r.predicted_ids}
    by_id = {c["class_id"]: c["class_description"]["info"] for c in context}
    for t in seen:
        assert by_id[t]["label"] == f"#{t}"
        r, g, b = track_colour(t)
        assert by_id[t]["color"] == (r << 24) | (g << 16) | (b << 8) | 0xFF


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


def _table_cell_by_cell(stage) -> str:
    """The cost table written the plain way, one cell at a time: the reference for the one-format version."""
    marks = {(int(t), int(d)) for t, d in zip(stage.matched_track_ids, stage.matched_det_indices)}
    lines = ["| track \\ det | " + " | ".join(f"d{int(d)}" for d in stage.det_indices) + " |", "|---|" + "---|" * len(stage.det_indices)]
    for r, tid in enumerate(stage.track_ids):
        cells = []
        for c, det in enumerate(stage.det_indices):
            v = f"{stage.cost[r, c]:.2f}"
            cells.append(f"**{v} ✓**" if (int(tid), int(det)) in marks else v if stage.allowed[r, c] else f"~~{v}~~")
        lines.append(f"| #{int(tid)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("seed", range(40))
def test_cost_table_equals_the_cell_by_cell_table(seed):
    from sort3d_viz.recording.cost_table import _matrix
    from tracker.record import stage_record

    rng = np.random.default_rng(seed)
    n, m = rng.integers(1, 12, size=2)
    cost = rng.choice([0.0, -0.0, 0.004999, 0.005, 1.0, 12.345, np.inf, np.nan, 1e9], size=(n, m)) * rng.choice([1, -1, 0.5], size=(n, m))
    allowed = rng.random((n, m)) < 0.4
    k = int(rng.integers(0, min(n, m) + 1))
    rows, cols = rng.permutation(n)[:k], rng.permutation(m)[:k]  # chosen pairs, some outside the gate
    stage = stage_record("s", "1 - IoU", "IoU >= 0.3", rng.permutation(100)[:n] + 1, rng.permutation(50)[:m], cost, allowed, rows, cols)
    assert _matrix(stage) == _table_cell_by_cell(stage)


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

    @property
    def offers(self):
        return self.inner.offers

    def frames(self, needs=EVERYTHING):
        for f in self.inner.frames(needs):
            if f.index > self.stop:
                raise KeyboardInterrupt
            yield f


def test_an_interrupted_run_keeps_its_frames_beside_the_earlier_recording(tmp_path):
    path = tmp_path / "cut.rrd"
    src = SyntheticSource("crossing")
    run_tracker(src, make_tracker("sort2d"), [RecordingSink(path, src.info, "sort2d", RecordingOptions(log_images=False))])  # a complete earlier run
    before = path.read_bytes()
    src = Interrupted(12)
    with pytest.raises(KeyboardInterrupt):
        run_tracker(src, make_tracker("depth"), [RecordingSink(path, src.info, "depth")])
    assert path.read_bytes() == before  # the earlier recording is untouched
    frames = component_by_frame(tmp_path / "cut.interrupted.rrd", L.TRACKS_2D, "Boxes2D:class_ids")
    assert max(frames) == 12
    assert not (tmp_path / "cut.partial.rrd").exists()


def test_ellipsoid_axes_rebuild_the_covariance_they_came_from():
    """Semi-axes along the rotation of the quaternion give back the covariance (tilted, axis-aligned, and with
    eigenvectors that needed a flip to make a proper rotation)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    A = rng.normal(size=(300, 3, 3))
    covs = np.concatenate([A @ np.swapaxes(A, 1, 2) + 0.01 * np.eye(3), np.diag([0.2, 0.2, 0.3])[None], np.diag([3.0, 1.0, 2.0])[None]])
    half, quats = ellipsoid_axes(covs, 0.95)
    R = Rotation.from_quat(quats).as_matrix()
    sigma = half / chi_scale(0.95, 3)
    np.testing.assert_allclose(R @ (sigma[:, :, None] ** 2 * np.swapaxes(R, 1, 2)), covs, rtol=1e-9, atol=1e-12)


def test_trails_follow_each_live_track_over_the_last_frames_and_leave_with_it(crossing_run):
    path, records, _ = crossing_run
    strips = component_by_frame(path, L.TRAJECTORIES_2D, "LineStrips2D:strips")
    classes = component_by_frame(path, L.TRAJECTORIES_2D, "LineStrips2D:class_ids")
    window = 30  # RecordingOptions.trail_frames
    checked = 0
    for k in sorted(records)[window:]:
        reported = {}
        for f in range(k - window + 1, k + 1):
            r = records[f]
            for tid, box in zip(r.output_ids.tolist(), r.output_boxes):
                reported.setdefault(tid, []).append([(box[0] + box[3]) / 2, box[4]])
        r = records[k]
        alive = (set(r.predicted_ids.tolist()) | set(r.births.tolist())) - {d.track_id for d in r.deaths}
        expected = {t: pts for t, pts in reported.items() if len(pts) >= 2 and t in alive}
        got = {t: np.array(pts) for t, pts in zip(classes.get(k, []), strips.get(k, []))}
        assert set(got) == set(expected), f"frame {k}"
        for t, pts in expected.items():
            np.testing.assert_allclose(got[t], np.array(pts), atol=PIXEL_STEP / 2 + 1e-3)  # (the file's eighth-pixel grid)
            checked += 1
    assert checked > 50


def test_depth_is_stored_in_whole_millimetres_with_unknown_as_zero():
    from sort3d_viz.recording import depth_millimetres

    d = np.array([[1.2344, 1.2346, np.nan], [np.inf, -3.0, 70.0]], np.float32)
    assert depth_millimetres(d).tolist() == [[1234, 1235, 0], [65535, 0, 65535]]


def test_ellipsoids_reaching_behind_the_camera_are_left_out():
    from sort3d_viz.recording.geometry import ellipsoid_axes, in_front_of_camera

    centres = np.array([[0.0, 0.0, 8.0], [0.0, 0.0, 8.0], [0.0, 0.0, 8.0]])
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, 0.6, 0.8], [0.0, -0.8, 0.6]])
    covs = np.stack([np.diag([0.2, 0.2, 0.3]), np.diag([0.2, 0.2, 40.0]), tilt @ np.diag([0.1, 40.0, 0.1]) @ tilt.T])
    h, q = ellipsoid_axes(covs, 0.95)
    # a well-placed track; a new one whose depth is unknown; one whose long axis is tilted towards the camera
    assert in_front_of_camera(centres, h, q).tolist() == [True, False, False]


def test_event_labels_never_overlap_and_each_person_gets_one_marker(crossing_run):
    from sort3d_viz.recording import label_positions

    rng = np.random.default_rng(0)
    for _ in range(50):
        pts = rng.uniform([0, 0], [200, 400], size=(rng.integers(1, 12), 2))
        labels = ["id switch gt 12 +1"] * len(pts)
        out = label_positions(pts, labels, 768)
        char, line = 768 / 60, 768 / 28
        for i in range(len(out)):
            for j in range(i):
                apart_u = abs(out[i, 0] - out[j, 0]) >= char * len(labels[0])
                assert apart_u or abs(out[i, 1] - out[j, 1]) >= line - 1e-6
    path, _, _ = crossing_run
    labels = component_by_frame(path, L.MARKERS_2D, "Points2D:labels")
    for frame, names in labels.items():
        people = [n.split(" gt ")[1].split()[0] for n in names]
        assert len(people) == len(set(people)), (frame, names)


def test_why_shows_the_whole_cause_of_the_events_on_screen(crossing_run):
    path, _, _ = crossing_run
    why = component_by_frame(path, L.EVENT_NOW, "TextDocument:text")
    events = component_rows(path, L.EVENTS, "TextLog:text")
    for frame, lines in events:
        for line in lines:
            if "(" in line and frame in why:
                shown = re.sub(r"\[(#\d+)\]\(recording://tracks\[#\d+\]\)", r"\1", why[frame][0])  # the links read as their #id
                assert line.split(": ", 1)[1] in shown, (frame, line)  # cause not cut


def test_a_comparison_stores_the_frames_once_and_model_depth_stays_within_budget(tmp_path):
    pytest.importorskip("onnx", reason="building test graphs needs the onnx package")
    from typer.testing import CliRunner

    from sort3d_viz.cli import app

    from .onnx_graphs import midas_like

    run = lambda *args: CliRunner().invoke(app, ["run", "synthetic:crossing", *args])  # noqa: E731
    assert run("-t", "depth", "-o", str(tmp_path / "one.rrd")).exit_code == 0
    assert run("-t", "sort2d,depth", "-o", str(tmp_path / "two.rrd")).exit_code == 0
    one, two = (tmp_path / "one.rrd").stat().st_size, (tmp_path / "two.rrd").stat().st_size
    assert two < 1.3 * one  # a second lane adds its boxes and tables, not another copy of the video
    assert len(component_rows(tmp_path / "two.rrd", L.RGB, "EncodedImage:blob")) == 90
    # A textured relative depth map every frame (brightness as 'disparity': worst case for PNG).
    model = midas_like(tmp_path / "bright.onnx")
    assert run("--depth", f"model:{model}", "-o", str(tmp_path / "model.rrd")).exit_code == 0
    assert (tmp_path / "model.rrd").stat().st_size / 90 <= 0.3e6
    maps = component_rows(tmp_path / "model.rrd", L.DEPTH, "EncodedDepthImage:blob")
    assert 1 < len(maps) <= 90


def test_the_size_before_sending_counts_what_the_columns_carry(tmp_path):
    """The free-space check before each send sees array bytes, label characters, 8 bytes a number,
    and image blobs once (they are counted as they arrive)."""
    import rerun as rr

    from sort3d_viz.recording.columns import ColumnBuffer, Strips

    sizes: list[int] = []
    rec = rr.RecordingStream("size-test")
    rec.save(str(tmp_path / "s.rrd"))
    buf = ColumnBuffer(rec, first_frame=1, fps=10.0, before_send=sizes.append)
    buf.add(1, "a", rr.Boxes2D, 2, centers=np.zeros((2, 2)), half_sizes=np.ones((2, 2)), labels=["d0 0.91", "d1 0.5"])
    buf.add(2, "a", rr.Boxes2D, 1, centers=np.zeros((1, 2)), half_sizes=np.ones((1, 2)), labels=["d0 1.00"])
    buf.add(1, "s", rr.Scalars, 1, scalars=[3.0])
    buf.add(1, "t", rr.LineStrips2D, 1, strips=Strips(np.zeros((3, 2)), np.array([3], np.int32)))
    buf.add(1, "i", rr.EncodedImage, 1, blob=[b"x" * 1000], media_type=["image/jpeg"])
    buf.flush()
    rec.flush()
    arrays = 2 * (2 * 2 * 8) + 2 * (1 * 2 * 8)
    assert sizes == [arrays + len("d0 0.91") + len("d1 0.5") + len("d0 1.00") + 64 * 2, 8 + 64, 3 * 2 * 8 + 4 + 64, 1000 + len("image/jpeg") + 64]


@pytest.mark.parametrize("depth", ["auto", "model"])
def test_an_uncalibrated_run_draws_each_ellipsoid_on_its_box(tmp_path, depth, scene_folder):
    """Without a calibration the tracker places depth with the same nominal camera the recording draws with
    (issue 27.1: it used f = 1000 about the image corner, the recording f = width about the centre, so a
    track's ellipsoid sat metres beside its box). Each drawn ellipsoid lies on its predicted box's ray, with
    the sequence's depth maps and with a depth model's (whose camera comes from the ground-plane fit)."""
    from typer.testing import CliRunner

    from sort3d_viz.cli import app

    seq = tmp_path / "crossing"
    scene_folder("crossing", seq)
    (seq / "camera.json").unlink()  # depth maps, no calibration
    rrd = tmp_path / "r.rrd"
    args = ["--depth", "auto"]
    if depth == "model":
        pytest.importorskip("onnx", reason="building test graphs needs the onnx package")
        from .onnx_graphs import row_ramp

        args = ["--depth", f"model:{row_ramp(tmp_path / 'ramp.onnx')}"]
    r = CliRunner().invoke(app, ["run", str(seq), "-o", str(rrd), "--no-images", *args])
    assert r.exit_code == 0, r.output
    centres = component_by_frame(rrd, L.COVARIANCE_3D, "Ellipsoids3D:centers")
    ids = component_by_frame(rrd, L.COVARIANCE_3D, "Ellipsoids3D:class_ids")
    boxes = component_by_frame(rrd, L.PREDICTIONS_3D, "Boxes3D:centers")
    box_ids = component_by_frame(rrd, L.PREDICTIONS_3D, "Boxes3D:class_ids")
    checked = 0
    for frame, c in centres.items():
        E, B = np.asarray(c, float).reshape(-1, 3), np.asarray(boxes[frame], float).reshape(-1, 3)
        where = {int(i): k for k, i in enumerate(np.asarray(box_ids[frame]).ravel())}
        for e, i in zip(E, np.asarray(ids[frame]).ravel()):
            b = B[where[int(i)]]
            np.testing.assert_allclose(e[:2] / e[2], b[:2] / b[2], atol=1e-3)  # the same ray from the camera
            checked += 1
    assert checked > 100
