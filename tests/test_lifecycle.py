"""Track lifecycle rules: birth, confirmation, reporting, coasting and deletion."""

import numpy as np
import pytest

from tracker import make_tracker


def _det(x, y=100.0, z=8.0, w=40.0, h=100.0, conf=0.9):
    return [x, y, z - 0.2, x + w, y + h, z + 0.2, conf]


def test_sort2d_reports_after_min_hits_and_ids_start_at_one():
    t = make_tracker("sort2d")
    frames = [[_det(100), _det(400)]] * 3 + [[]] * 2 + [[_det(100), _det(400)]] * 6
    reported = []
    for dets in frames:
        rec = t.step(np.array(dets))
        reported.append(sorted(rec.output_ids.tolist()))
    # Warm-up frames (frame_count <= min_hits) report at once; ids start at 1.
    assert reported[0] == [1, 2]
    assert reported[2] == [1, 2]
    # Two missed frames with max_age=1: the first tracks die, nothing is reported while missing.
    assert reported[3] == [] and reported[4] == []
    # New tracks get new ids, and are shown only after min_hits=3 consecutive matches.
    assert reported[5] == [] and reported[6] == [] and reported[7] == []
    assert reported[8] == [3, 4]


def test_sort2d_deletes_after_max_age_and_records_deaths():
    t = make_tracker("sort2d", max_age=2)
    t.step(np.array([_det(100)]))
    deaths = []
    for _ in range(4):
        rec = t.step(np.empty((0, 7)))
        deaths.append([(d.track_id, d.reason) for d in rec.deaths])
    # time_since_update reaches 3 > max_age=2 on the third empty frame.
    assert deaths == [[], [], [(1, "tentative_miss")], []]


def test_depth_tracker_coasts_through_an_occlusion_and_keeps_the_id():
    t = make_tracker("depth", max_age_seconds=0.5)  # 15 frames at the default 30 fps
    seq = [[_det(100 + 5 * k)] for k in range(8)] + [[] for _ in range(6)] + [[_det(100 + 5 * k)] for k in range(14, 20)]
    ids = []
    for k, dets in enumerate(seq):
        rec = t.step(np.array(dets).reshape(-1, 7))
        ids.append(rec.output_ids.tolist())
    assert ids[1] == [] and ids[2] == [1]  # confirmed on its third detection
    assert all(i == [] for i in ids[8:14])  # coasting tracks are not reported (nothing hides them)
    assert ids[14] == [1]  # recovered after 6 missed frames, same id, reported at once (no other track wanted it)


def test_depth_tracker_deletes_a_track_lost_longer_than_max_age_seconds():
    t = make_tracker("depth", max_age_seconds=0.2, frame_rate=10.0)  # 2 frames
    for k in range(4):
        t.step(np.array([_det(100 + 5 * k)]))
    reasons = [[(d.track_id, d.reason) for d in t.step(np.empty((0, 7))).deaths] for _ in range(3)]
    assert reasons == [[], [], [(1, "max_age")]]


def test_depth_tracker_drops_unconfirmed_tracks_on_first_miss():
    t = make_tracker("depth")
    t.step(np.array([_det(100)]))
    rec = t.step(np.empty((0, 7)))
    assert [(d.track_id, d.reason) for d in rec.deaths] == [(1, "tentative_miss")]


def test_depth_gate_keeps_a_track_from_jumping_to_a_person_at_another_depth():
    """Two people overlap in the image; the depth tracker follows depth, sort2d cannot tell."""
    t = make_tracker("depth")
    for k in range(6):
        t.step(np.array([_det(100 + 2 * k, z=6.0)]))
    # The near person vanishes; a far person appears at the same image place.
    rec = t.step(np.array([_det(112, z=12.0)]))
    assert rec.matched_track_ids.tolist() == []
    assert rec.births.tolist() == [2]
    stage = rec.stages[0]
    assert not stage.allowed[0, 0]


def test_step_record_describes_the_decision():
    t = make_tracker("depth")
    for k in range(4):
        rec = t.step(np.array([_det(100 + 3 * k), _det(400 - 3 * k, z=12.0)]))
    assert rec.predicted_ids.tolist() == [1, 2]
    mean, cov = rec.prediction(2)
    # [u, v, w, h] in the image and [x, y, z] in metres, each with a velocity
    assert rec.state_names[:7] == ("u", "v", "w", "h", "x", "y", "z") and mean.shape == (14,) and cov.shape == (14, 14)
    assert rec.stages[0].cost.shape == (2, 2)
    assert sorted(zip(rec.matched_track_ids.tolist(), rec.matched_det_indices.tolist())) == [(1, 0), (2, 1)]
    assert sorted(zip(rec.output_ids.tolist(), rec.output_det_indices.tolist())) == [(1, 0), (2, 1)]
    # Where each track is, in camera metres: the far one 12 m away, the near one 8 m.
    assert rec.predicted_points.shape == (2, 3)
    np.testing.assert_allclose(rec.predicted_points[:, 2], [8.0, 12.0], atol=0.3)


@pytest.mark.parametrize("name", ["sort2d", "depth"])
def test_a_step_record_is_a_whole_frozen_record(name):
    """Records are made without the dataclass __init__ (record.step_record): they must still hold
    every field, work with dataclasses' functions and refuse changes."""
    import dataclasses

    from tracker.record import StepRecord, step_record

    t = make_tracker(name)
    for k in range(4):
        rec = t.step(np.array([_det(100 + 3 * k), _det(400 - 3 * k, z=12.0)]))
    names = [f.name for f in dataclasses.fields(StepRecord)]
    assert sorted(vars(rec)) == sorted(names)
    assert dataclasses.replace(rec, frame=99).frame == 99 and rec.frame == 4
    with pytest.raises(dataclasses.FrozenInstanceError):
        rec.frame = 0  # type: ignore[misc]
    with pytest.raises(TypeError, match=f"all {len(names)} fields"):
        step_record(frame=1)


def test_bad_descriptors_raise_a_clear_error():
    t = make_tracker("depth")
    try:
        t.step(np.array([[0, 0, np.nan, 10, 10, np.nan, 1.0]]), frame=7)
    except ValueError as exc:
        assert "frame 7" in str(exc) and "row 0" in str(exc)
    else:
        raise AssertionError("NaN depth must be rejected by a depth tracker")
    # A 2D tracker does not need depth.
    make_tracker("sort2d").step(np.array([[0, 0, np.nan, 10, 10, np.nan, 1.0]]))


@pytest.mark.parametrize("name", ["sort2d", "depth"])
def test_each_bad_detection_is_named_by_row_and_what_is_wrong(name):
    good = [10.0, 20.0, 5.0, 50.0, 120.0, 6.0, 0.9]
    cases = [
        (1, 0, np.inf, "non-finite box"), (2, 4, np.nan, "non-finite box"), (1, 3, 3e8, "beyond"),
        (2, 0, -3e8, "beyond"), (1, 3, 10.0, "zero width or height"), (2, 4, 19.0, "zero width or height"),
    ]
    for row, col, value, words in cases:
        dets = np.array([good, good, good])
        dets[row, col] = value
        with pytest.raises(ValueError, match=rf"frame 5: detection row {row} .*{words}"):
            make_tracker(name).step(dets, frame=5)
    depth_only = np.array([good, good])
    depth_only[1, 5] = np.nan
    if name == "depth":
        with pytest.raises(ValueError, match="row 1 has a non-finite box or depth"):
            make_tracker(name).step(depth_only, frame=5)
        behind = np.array([good, good])
        behind[1, [2, 5]] = [0.0, 0.0]  # depth 0 used to pass as a person at the camera
        with pytest.raises(ValueError, match="row 1 has depth 0..0: depth is metres in front of the camera"):
            make_tracker(name).step(behind, frame=5)
    else:  # a 2D tracker never looks at depth, however odd
        depth_only[0, 2] = 5e9
        assert make_tracker(name).step(depth_only, frame=5).frame == 5
        depth_only[0, [2, 5]] = [-1.0, 0.0]
        assert make_tracker(name).step(depth_only, frame=6).frame == 6


def test_low_score_detections_continue_tracks_but_never_start_one():
    """ByteTrack's policy: a partly hidden person scores low; that box keeps their track, a lone one starts nothing."""
    t = make_tracker("depth")
    for k in range(4):
        t.step(np.array([_det(100 + 4 * k)]))
    rec = t.step(np.array([_det(116, conf=0.3), _det(600, conf=0.3)]))  # the person, dimmer; a stray box
    assert rec.matched_track_ids.tolist() == [1] and rec.matched_det_indices.tolist() == [0]
    assert rec.stages[[s.name for s in rec.stages].index("low score")].matched_det_indices.tolist() == [0]
    assert rec.births.tolist() == [] and 1 in rec.unmatched_det_indices.tolist()
    rec = t.step(np.array([_det(120, conf=0.05)]))  # below the floor: ignored, the track coasts
    assert rec.matched_track_ids.tolist() == [] and rec.births.tolist() == []


def test_a_track_hidden_behind_a_nearer_one_is_reported_at_its_prediction_for_a_moment():
    t = make_tracker("depth", frame_rate=10.0, report_hidden_seconds=0.2)  # 2 frames
    for k in range(5):  # far person at 12 m walks left to right, near person at 5 m stands
        t.step(np.array([_det(100 + 10 * k, z=12.0, w=30, h=75), _det(150, y=60, z=5.0, w=80, h=200)]))
    reported = []
    for k in range(5, 10):  # the far one is now behind the near one and not detected
        rec = t.step(np.array([_det(150, y=60, z=5.0, w=80, h=200)]))
        reported.append(sorted(rec.output_ids.tolist()))
    assert reported[:2] == [[1, 2], [1, 2]] and reported[2:] == [[2], [2], [2]]
    assert rec.output_det_indices.tolist() == [0]  # the hidden track was shown, but took no detection


def test_a_refound_track_whose_detection_another_track_wanted_is_shown_only_once_it_holds():
    t = make_tracker("depth", report_after_gap=2)
    for k in range(5):  # two people side by side at one depth, their boxes overlapping
        t.step(np.array([_det(100 + 2 * k), _det(120 + 2 * k)]))
    for k in range(5, 8):  # the first is not detected for three frames
        t.step(np.array([_det(120 + 2 * k)]))
    rec = t.step(np.array([_det(116), _det(136)]))  # back: its box is in both tracks' gates
    assert set(rec.matched_track_ids.tolist()) == {1, 2}
    assert rec.output_ids.tolist() == [2]  # #1 re-found in a contested match: not shown yet
    rec = t.step(np.array([_det(118), _det(138)]))
    assert sorted(rec.output_ids.tolist()) == [1, 2]


def test_a_track_found_again_is_refiltered_as_if_seen_along_the_straight_line():
    """OC-SORT's re-update: after a gap the filter is what it would be had the person been detected,
    frame by frame, on the straight line between the last and the new detection."""
    seen = [_det(100 + 8 * k) for k in range(6)]
    back = _det(100 + 8 * 5 + 10)
    line = [_det(100 + 8 * 5 + 2 * j) for j in range(1, 6)]  # 10 px over the 5 frames of the gap

    gap = make_tracker("depth", use_depth=False)
    for d in seen:
        gap.step(np.array([d]))
    for _ in range(4):
        gap.step(np.empty((0, 7)))
    rec = gap.step(np.array([back]))
    assert rec.reupdated_ids.tolist() == [1]

    straight = make_tracker("depth", use_depth=False)
    for d in seen + line:
        straight.step(np.array([d]))
    np.testing.assert_allclose(gap.x, straight.x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(gap.P, straight.P, rtol=1e-9, atol=1e-9)

    plain = make_tracker("depth", use_depth=False, reupdate_after_gap=False)
    for d in seen:
        plain.step(np.array([d]))
    for _ in range(4):
        plain.step(np.empty((0, 7)))
    assert plain.step(np.array([back])).reupdated_ids.tolist() == []
    assert not np.allclose(plain.P, straight.P, rtol=0.05)  # coasting left its uncertainty behind


@pytest.mark.parametrize("name", ["sort2d", "iou3d", "euclid3d", "depth"])
def test_the_record_says_which_tracks_are_alive_and_where_each_reported_box_came_from(name):
    from sort3d_viz.pipeline import run_tracker
    from sort3d_viz.sources.synthetic import SyntheticSource

    from .sinks import CallSink

    records = []
    run_tracker(SyntheticSource("crowd", seed=2), make_tracker(name), [CallSink(lambda frame, desc, rec: records.append(rec))])
    for before, rec in zip(records, records[1:]):
        # alive after a frame = predicted in the next, plus those whose prediction failed
        failed = {d.track_id for d in rec.deaths if d.reason == "invalid_prediction"}
        assert set(before.alive_ids.tolist()) == set(rec.predicted_ids.tolist()) | failed
    for rec in records:
        assert set(rec.output_ids.tolist()) <= set(rec.alive_ids.tolist()) | {d.track_id for d in rec.deaths}
        pairs = set(zip(rec.matched_track_ids.tolist(), rec.matched_det_indices.tolist()))
        for i in rec.output_ids.tolist():
            d = rec.detection_of(i)
            assert d is None or i in rec.births.tolist() or (i, d) in pairs


@pytest.mark.parametrize("name", ["sort2d", "depth"])
def test_reset_gives_what_a_new_tracker_gives(name):
    from sort3d_viz.pipeline import run_tracker
    from sort3d_viz.sources.synthetic import SyntheticSource

    from .sinks import CallSink

    def rows(tracker):
        out = []
        run_tracker(SyntheticSource("crowd", seed=1), tracker, [CallSink(lambda f, d, rec: out.append((rec.output_ids.tolist(), np.nan_to_num(rec.output_boxes, nan=-1.0).round(6).tolist())))])
        return out

    used = make_tracker(name)
    first = rows(used)
    used.reset()
    assert rows(used) == first == rows(make_tracker(name))
