"""The track inspector: each track's history read back from a real recording, against the tracker's own records."""

from __future__ import annotations

import numpy as np
import pytest

from sort3d_viz.pipeline import run_tracker
from sort3d_viz.recording import RecordingSink
from sort3d_viz.recording.readback import RrdReader, component_by_frame, entity_paths
from sort3d_viz.recording.track_stats import HISTORY_STEPS, SERIES_NAMES, TRACK_STATS
from sort3d_viz.sources.synthetic import SyntheticSource
from tracker import make_tracker

from .sinks import CallSink


def _run(tmp_path_factory, tracker: str):
    path = tmp_path_factory.mktemp("stats") / f"crossing-{tracker}.rrd"
    src = SyntheticSource("crossing")
    records = {}
    keep = CallSink(lambda frame, desc, record: records.__setitem__(frame.index, record))
    run_tracker(src, make_tracker(tracker), [RecordingSink(path, src.info, tracker), keep])
    return path, records, src.info.fps


@pytest.fixture(scope="module")
def depth_run(tmp_path_factory):
    return _run(tmp_path_factory, "depth")


@pytest.fixture(scope="module")
def sort2d_run(tmp_path_factory):
    return _run(tmp_path_factory, "sort2d")


def _histories(path) -> dict[int, dict[int, np.ndarray]]:
    """track id -> frame -> its values (one per series), as the recording holds them."""
    ids = sorted(int(p.rsplit("/", 1)[1]) for p in entity_paths(path) if p.startswith(f"/{TRACK_STATS}/"))
    return {t: {f: np.asarray(v, float) for f, v in component_by_frame(path, f"{TRACK_STATS}/{t}", "Scalars:scalars").items()} for t in ids}


def test_each_reported_track_has_its_history_on_exactly_its_predicted_frames(depth_run):
    path, records, _ = depth_run
    hist = _histories(path)
    reported = {int(t) for r in records.values() for t in r.output_ids}
    assert set(hist) == reported and len(hist) >= 4  # never-reported tentative tracks have none
    for tid, rows in hist.items():
        predicted = {f for f, r in records.items() if tid in r.predicted_ids}
        assert set(rows) == predicted, tid
        assert all(len(v) == len(SERIES_NAMES) for v in rows.values())


def test_coasting_score_and_depth_are_the_records_own(depth_run):
    path, records, _ = depth_run
    checked = coasted = 0
    for tid, rows in _histories(path).items():
        for f, v in rows.items():
            r = records[f]
            matched = tid in r.matched_track_ids
            assert v[5] == (0.0 if matched else 1.0), (tid, f)
            coasted += not matched
            k = int(np.flatnonzero(r.predicted_ids == tid)[0])
            depth = (r.predicted_boxes[k, 2] + r.predicted_boxes[k, 5]) / 2
            assert v[3] == pytest.approx(depth, abs=0.5 / HISTORY_STEPS[3])
            out = np.flatnonzero(r.output_ids == tid)
            if matched and len(out):
                assert v[2] == pytest.approx(r.output_scores[out[0]], abs=0.5 / HISTORY_STEPS[2])
            else:
                assert np.isnan(v[2])
            checked += 1
    assert checked > 100 and coasted > 0


def test_speed_is_in_metres_a_second_and_matches_land_inside_their_gates(depth_run):
    """The crossing scene's people walk at 0.79, 1.0 and 1.57 m/s; most matches land inside their metric gate."""
    path, records, fps = depth_run
    speeds, gated = [], []
    for rows in _histories(path).values():
        frames = sorted(rows)
        # matched this frame and the one before, after the first few frames' fit (a coasting track slows, as
        # the filter's velocity decays: the crossing's hidden walker shows that)
        speeds += [rows[f][0] for a, f in zip(frames[5:], frames[6:]) if rows[a][5] == rows[f][5] == 0 and f == a + 1]
        gated += [rows[f][1] for f in frames if np.isfinite(rows[f][1])]
    assert len(speeds) > 50 and 0.7 < float(np.median(speeds)) < 1.6, np.median(speeds)
    assert len(gated) > 50 and np.mean(np.array(gated) <= 1.0 + 1 / 64) > 0.9


def test_a_2d_tracker_has_speeds_in_pixels_and_no_depth(sort2d_run):
    path, _, _ = sort2d_run
    hist = _histories(path)
    assert hist
    values = np.array([v for rows in hist.values() for v in rows.values()])
    assert np.isnan(values[:, 3]).all() and np.isnan(values[:, 1]).all()  # no depth, no metric gate
    assert np.nanmedian(values[:, 0]) > 5.0  # pixels a second, not metres
    assert np.nanmedian(values[:, 4]) > 1.0  # σ in pixels


def test_the_blueprint_has_the_inspector_naming_the_series(depth_run):
    path, _, _ = depth_run
    reader = RrdReader(path)
    text = " ".join(str(column.to_pylist()) for chunk in reader.stream(store=reader.blueprints()[-1])
                    for column in chunk.to_record_batch().columns if "timestamp" not in str(column.type))
    assert "'Track inspector'" in text and f"'{TRACK_STATS}'" in text  # the view, on the histories
    assert SERIES_NAMES[1] in text  # its series named once, as the view's defaults


def test_speeds_are_over_the_ground_when_the_camera_moves(tmp_path, shared):
    """KITTI 0013's car drives past people (ego poses): camera-relative speeds would be the car's, several m/s."""
    det = shared("data", "KITTI", "tracking", "training", "det_pointrcnn_Pedestrian", "0013.txt")
    out = tmp_path / "k.rrd"
    from typer.testing import CliRunner

    from sort3d_viz.cli import app

    assert CliRunner().invoke(app, ["run", str(det), "-o", str(out)]).exit_code == 0
    hist = _histories(out)
    speeds = [v[0] for rows in hist.values() for f, v in sorted(rows.items())[3:] if v[5] == 0 and np.isfinite(v[0])]
    assert len(speeds) > 30 and 0.2 < float(np.median(speeds)) < 2.5, np.median(speeds)


def test_an_empty_or_unplaced_gate_gives_no_figure_and_no_warning(depth_run):
    """A gate of NaNs (a track not placed yet) once printed numpy's 'invalid value' warning in every run."""
    import dataclasses
    import warnings

    from sort3d_viz.recording.track_stats import TrackHistories

    _, records, fps = depth_run
    h = TrackHistories(fps)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for f in sorted(records):
            r = records[f]
            if r.gate_covariances is not None and len(r.predicted_ids):
                gates = r.gate_covariances.copy()
                gates[0] = np.nan
                r = dataclasses.replace(r, gate_covariances=gates)
            h.add(r)
    assert h.rest()


def test_the_manoeuvre_probability_is_the_trackers_own_mode_probability(depth_run, sort2d_run):
    """The depth tracker's motion modes (steady, manoeuvring): each track's predicted probability of the second."""
    path, records, _ = depth_run
    checked = 0
    for tid, rows in _histories(path).items():
        for f, v in rows.items():
            r = records[f]
            assert r.mode_names == ("steady", "manoeuvring")
            k = int(np.flatnonzero(r.predicted_ids == tid)[0])
            assert v[6] == pytest.approx(r.predicted_mode_probabilities[k, 1], abs=0.5 / HISTORY_STEPS[6])
            checked += 1
    assert checked > 100
    values = np.array([v for rows in _histories(sort2d_run[0]).values() for v in rows.values()])
    assert np.isnan(values[:, 6]).all()  # one motion model: no such series
