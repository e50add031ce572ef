"""Tracker invariants on generated detection streams (hypothesis): a clear ValueError at the door, or a step that keeps.

Streams mix people walking with what real detectors and files produce: empty frames, duplicate
boxes, zero, negative, infinite and NaN sizes, huge coordinates, scores outside 0..1, depth NaN or
0. Every tracker must either refuse the frame with a ``ValueError`` naming it (and be left as it
was) or take it keeping: ids unique and never reused, finite states, symmetric positive
semi-definite covariances, every detection and every predicted track accounted for once, and a
record consistent with the output.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tracker import TRACKERS, make_tracker

PEOPLE = [(100.0 + 150 * i, 200.0 + 20 * i, 60.0, 150.0, 5.0 + 2 * i) for i in range(6)]  # x, y, w, h, depth

special = st.sampled_from(["ok", "ok", "ok", "ok", "duplicate", "zero_size", "negative_size", "nan", "inf", "huge", "score", "depth_nan", "depth_zero"])


@st.composite
def frames(draw) -> list[np.ndarray]:
    """A stream of up to 12 frames of descriptors ``[x1, y1, z1, x2, y2, z2, score]``."""
    out = []
    for k in range(draw(st.integers(1, 12))):
        rows = []
        for p in draw(st.lists(st.integers(0, len(PEOPLE) - 1), max_size=8)):
            x, y, w, h, z = PEOPLE[p]
            x += 3.0 * k + draw(st.floats(-4, 4))
            row = [x, y, z - 0.3, x + w, y + h, z + 0.3, draw(st.floats(0.05, 1.0))]
            kind = draw(special)
            if kind == "duplicate":
                rows.append(list(row))
            elif kind == "zero_size":
                row[3] = row[0]
            elif kind == "negative_size":
                row[4] = row[1] - 10
            elif kind == "nan":
                row[draw(st.sampled_from([0, 1, 3, 4]))] = float("nan")
            elif kind == "inf":
                row[draw(st.sampled_from([0, 3, 4]))] = float("inf")
            elif kind == "huge":
                scale = draw(st.sampled_from([1e6, 1e9, 1e15, 1e30, 1e150, 1e200, 1e300, 1e305]))  # 1e305 x 1e3: sums overflow
                row[0], row[1], row[3], row[4] = row[0] * scale, row[1] * scale, row[3] * scale, row[4] * scale
            elif kind == "score":
                row[6] = draw(st.sampled_from([-3.0, 0.0, 1.5, 100.0, float("nan")]))
            elif kind == "depth_nan":
                row[2] = row[5] = float("nan")
            elif kind == "depth_zero":
                row[2] = row[5] = 0.0
            rows.append(row)
        out.append(np.array(rows, float).reshape(-1, 7))
    return out


def _state(t) -> tuple:
    return (t.frame_count, t._next_id, t.x.copy(), t.P.copy(), t.counters.ids.copy())


def _check_record(t, dets: np.ndarray, r, seen: set[int]) -> None:
    m = len(dets)
    matched, unmatched = r.matched_det_indices.tolist(), r.unmatched_det_indices.tolist()
    assert sorted(matched + unmatched) == list(range(m)), "every detection matched or unmatched, once"
    tracks = r.matched_track_ids.tolist() + r.unmatched_track_ids.tolist()
    assert sorted(tracks) == sorted(r.predicted_ids.tolist()), "every predicted track matched or unmatched, once"
    born = r.births.tolist()
    assert not set(born) & seen and len(set(born)) == len(born), "ids are never reused"
    assert set(r.birth_det_indices.tolist()) <= set(unmatched)
    seen.update(born)
    assert set(r.output_ids.tolist()) <= set(r.alive_ids.tolist()) <= seen
    assert len(set(r.alive_ids.tolist())) == len(r.alive_ids)
    assert len(r.output_det_indices) == len(r.output_ids) and all(-1 <= d < m for d in r.output_det_indices.tolist())
    assert np.isfinite(r.output_boxes[:, [0, 1, 3, 4]]).all()
    assert np.isfinite(t.x).all(), "finite states"
    P = t.P
    assert np.isfinite(P).all()
    assert np.allclose(P, np.swapaxes(P, 1, 2), rtol=1e-6, atol=1e-6 * (1 + np.abs(P).max(initial=0))), "symmetric covariances"
    if len(P):
        eig = np.linalg.eigvalsh(0.5 * (P + np.swapaxes(P, 1, 2)))
        assert (eig >= -1e-6 * np.abs(eig).max(axis=1, keepdims=True) - 1e-9).all(), "positive semi-definite covariances"


@pytest.mark.parametrize("name", list(TRACKERS))
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(stream=frames())
def test_every_tracker_refuses_at_the_door_or_keeps_its_invariants(name, stream):
    t = make_tracker(name)
    seen: set[int] = set()
    for k, dets in enumerate(stream, 1):
        before = _state(t)
        try:
            r = t.step(dets, frame=k)
        except ValueError as exc:
            assert str(exc).startswith(f"frame {k}: "), exc  # names the frame
            after = _state(t)
            assert after[:2] == before[:2] and all(np.array_equal(a, b, equal_nan=True) for a, b in zip(after[2:], before[2:])), "a refused frame changes nothing"
            continue
        _check_record(t, dets, r, seen)


@pytest.mark.parametrize("name", list(TRACKERS))
def test_ten_thousand_boxes_in_one_frame(name):
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 20000, (10_000, 2))
    z = rng.uniform(2, 40, 10_000)
    dets = np.column_stack([xy, z - 0.2, xy + [40.0, 100.0], z + 0.2, rng.uniform(0.8, 1.0, 10_000)])  # confident: every box starts a track
    t = make_tracker(name)
    seen: set[int] = set()
    for k in range(1, 3):  # births, then the dense 10,000 x 10,000 stage (about 8 s a frame for depth, hence two frames)
        r = t.step(dets + rng.normal(0, 1.0, dets.shape) * [1, 1, 0, 1, 1, 0, 0], frame=k)
        _check_record(t, dets, r, seen)
    assert len(r.matched_det_indices) > 9_000  # the same crowd, found again the next frame
