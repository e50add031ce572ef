"""Each track's whole life as a document in the recording, and the "Why" view's links to it."""

import re

import pytest

from sort3d_viz.pipeline import run_tracker
from sort3d_viz.recording import RecordingSink
from sort3d_viz.recording.readback import component_by_frame, entity_paths
from sort3d_viz.recording.track_life import TRACKS, TrackLives, link_tracks
from sort3d_viz.sources.synthetic import SyntheticSource
from tracker import make_tracker

from .sinks import CallSink


@pytest.fixture(scope="module")
def crossing_sort2d(tmp_path_factory):
    """SORT on the crossing scene: person 2 walks behind person 1 and comes back as a new track (README's picture)."""
    path = tmp_path_factory.mktemp("life") / "crossing-sort2d.rrd"
    src = SyntheticSource("crossing")
    records = []
    run_tracker(src, make_tracker("sort2d"), [RecordingSink(path, src.info, "sort2d"), CallSink(lambda f, d, r: records.append(r))])
    return path, records


def _doc(path, tid: int) -> str:
    return component_by_frame(path, TRACKS, "life")[-1][tid]  # instance k: track #k


def test_every_track_has_its_life_and_each_frame_is_told_once(crossing_sort2d):
    """Each frame a track was predicted appears in exactly one of its runs, as matched (by the stage) or coasting,
    as the records say; born, confirmed and deleted at the records' frames."""
    path, records = crossing_sort2d
    lives = TrackLives()
    for r in records:
        lives.add(r)
    ids = sorted({int(t) for r in records for t in r.births})
    assert lives.ids == ids
    assert f"/{TRACKS}" in entity_paths(path)
    for tid in ids:
        doc = _doc(path, tid)
        told: dict[int, str] = {}
        for a, b, state in re.findall(r"^- frames? (\d+)(?:–(\d+))?: (matched by iou|coasting)$", doc, re.M):
            for f in range(int(a), int(b or a) + 1):
                assert f not in told, (tid, f)
                told[f] = state
        expected = {r.frame: ("matched by iou" if tid in r.matched_track_ids else "coasting") for r in records if tid in r.predicted_ids}
        assert told == expected, tid
        born = next(r for r in records if tid in r.births)
        assert f"- frame {born.frame}: born from detection d" in doc
        death = next((r for r in records if tid in r.death_ids), None)
        assert (f"- frame {death.frame}: deleted (" in doc) if death else doc.endswith("alive at the end of the run")


def test_the_switch_is_in_both_tracks_lives_and_why_links_them(crossing_sort2d):
    path, _ = crossing_sort2d
    old = _doc(path, 4)
    assert "frame 33: deleted (max age" in old and "- frame 67: id switch gt 2: track #4 -> #27" in old
    assert "- frame 67: id switch gt 2: track #4 -> #27" in _doc(path, 27)
    assert old.index("frame 33: deleted") < old.index("frame 67: id switch")  # in the order it happened
    why = component_by_frame(path, "why", "TextDocument:text")[67][0]
    assert "track [#4](recording://tracks[#4]) -> [#27](recording://tracks[#27])" in why


def test_links_name_the_lane_folder_once_per_track():
    assert (link_tracks("track #4 -> #27 (old track #4 was deleted)", "depth/tracks")
            == "track [#4](recording://depth/tracks[#4]) -> [#27](recording://depth/tracks[#27]) (old track #4 was deleted)")
