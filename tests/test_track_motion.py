"""The image motion read off the tracks when no frames or gmc.txt give it: a camera's jump is found and
followed; a still camera, or a few people turning together, move nobody."""

import numpy as np
import pytest

from tracker import make_tracker
from tracker.track_motion import TrackMotionConfig, image_motion_from_tracks
from tracker.view import View

RNG = np.random.default_rng(7)


def _people(n: int = 8) -> np.ndarray:
    """``n`` boxes of people of different sizes spread over a 1920 x 1080 image, none overlapping."""
    x = np.linspace(60, 1700, n)
    h = np.linspace(80, 240, n)
    y = np.linspace(300, 700, n)
    return np.column_stack([x, y, x + 0.4 * h, y + h])


def _moved(boxes: np.ndarray, shift=(0.0, 0.0), scale: float = 1.0, noise: float = 1.0) -> np.ndarray:
    out = boxes * scale + np.array([shift[0], shift[1], shift[0], shift[1]])
    return out + RNG.normal(0.0, noise, out.shape)


def test_a_camera_jump_is_found_with_its_scale():
    pred = _people()
    clutter = np.array([[900.0, 100.0, 940.0, 200.0], [1500.0, 50.0, 1530.0, 130.0]])
    dets = np.vstack([_moved(pred, (35.0, -20.0), 1.01), clutter])
    A, agreed = image_motion_from_tracks(pred, dets)
    assert A is not None and agreed == len(pred)
    assert A[0, 0] == pytest.approx(1.01, abs=0.005) and A[0, 1] == 0.0 and A[1, 1] == A[0, 0]
    centres = np.column_stack([(pred[:, 0] + pred[:, 2]) / 2, (pred[:, 1] + pred[:, 3]) / 2])
    moved = centres @ A[:, :2].T + A[:, 2]
    expected = centres * 1.01 + [35.0, -20.0]
    assert np.abs(moved - expected).max() < 2.0


def test_a_still_camera_gives_no_estimate():
    pred = _people()
    A, agreed = image_motion_from_tracks(pred, _moved(pred, noise=2.0))
    assert A is None and agreed == len(pred)


def test_a_few_people_turning_together_are_not_the_camera():
    pred = _people(8)
    dets = _moved(pred)
    dets[:3] = _moved(pred[:3], (40.0, 0.0))  # three walkers step aside together, five stand
    assert image_motion_from_tracks(pred, dets)[0] is None
    dets = _moved(pred, (40.0, 0.0))
    dets[:2] = _moved(pred[:2])  # the other way round: six moved with the camera, two stayed in place
    A, agreed = image_motion_from_tracks(pred, dets)
    assert A is not None and agreed == 6


def test_too_few_tracks_to_tell():
    pred = _people(2)
    assert image_motion_from_tracks(pred, _moved(pred, (50.0, 0.0)))[0] is None
    assert image_motion_from_tracks(pred, _moved(pred, (50.0, 0.0)), TrackMotionConfig(min_support=1, margin=1))[0] is not None


def _descriptors(boxes: np.ndarray) -> np.ndarray:
    return np.column_stack([boxes[:, 0], boxes[:, 1], np.full(len(boxes), np.nan), boxes[:, 2], boxes[:, 3],
                            np.full(len(boxes), np.nan), np.full(len(boxes), 0.9)])


def _jumped(view: View | None = None, **settings):
    """Six people standing still for 8 frames, then the camera jumps 1.5 box widths to the left."""
    t = make_tracker("depth", use_depth=False, **settings)
    people = _people(6)
    for _ in range(8):
        before = t.step(_descriptors(people))
    return before, t.step(_descriptors(people + [120.0, 0.0, 120.0, 0.0]), view=view)


def test_the_tracker_follows_a_camera_jump_it_reads_off_its_tracks():
    before, plain = _jumped(image_motion_from_tracks=False)
    assert len(plain.matched_track_ids) == 0 and len(plain.births) == 6  # every identity lost
    assert "image_shift_from_tracks" not in plain.diagnostics
    before, record = _jumped()
    assert sorted(record.matched_track_ids.tolist()) == sorted(before.output_ids.tolist())
    assert len(record.births) == 0
    assert record.diagnostics["image_shift_from_tracks"] == pytest.approx(120.0, abs=1.0)  # what the debugger plots
    # the two smallest people moved more than their own height: too far to pair, they follow the four who agreed
    assert record.diagnostics["tracks_agreeing_on_shift"] == 4


def test_an_image_motion_the_view_gives_is_used_instead():
    still = View(image_motion=np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    _, record = _jumped(view=still)  # told the camera did not move: nothing is read off the tracks
    assert "image_shift_from_tracks" not in record.diagnostics
    assert len(record.matched_track_ids) == 0


def test_a_recorded_run_without_frames_plots_the_shift_it_read(tmp_path):
    """A MOTChallenge folder of detections only (no frames, no gmc.txt) whose camera jumps at frame 11: the
    recording's stats carry the shift the tracker read off its tracks, and no identity is lost to the jump."""
    from typer.testing import CliRunner

    from sort3d_viz.cli import app
    from sort3d_viz.recording.readback import component_rows

    seq = tmp_path / "JUMP-01"
    (seq / "det").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=JUMP-01\nimDir=img1\nframeRate=25\nseqLength=20\nimWidth=1920\nimHeight=1080\nimExt=.jpg\n")
    people = _people(6)
    lines = []
    for frame in range(1, 21):
        boxes = people + ([120.0, 0.0, 120.0, 0.0] if frame >= 11 else 0.0)
        lines += [f"{frame},-1,{b[0]:.1f},{b[1]:.1f},{b[2] - b[0]:.1f},{b[3] - b[1]:.1f},0.9,-1,-1,-1" for b in boxes]
    (seq / "det" / "det.txt").write_text("\n".join(lines) + "\n")
    rec, res = tmp_path / "jump.rrd", tmp_path / "jump.txt"
    result = CliRunner().invoke(app, ["run", str(seq), "--depth", "none", "--no-images", "-o", str(rec), "--results", str(res)])
    assert result.exit_code == 0, result.output
    shift = {f: v[0] for f, v in component_rows(rec, "stats/image_shift_from_tracks", "Scalars:scalars")}
    assert shift[11] == pytest.approx(120.0, abs=1.0) and shift[10] == 0.0 and shift[12] == 0.0
    rows = np.loadtxt(res, delimiter=",", ndmin=2)
    assert len(np.unique(rows[:, 1])) == 6  # the same six identities before and after the jump
