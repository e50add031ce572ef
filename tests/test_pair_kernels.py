"""The depth step's compiled kernels against their numpy references: pair by pair, and over whole real runs.

Each kernel (``tracker.pair_kernels``, the heading in ``tracker.direction``, the Kalman update, the ground warp) is held to
its reference on random inputs; then whole sequences run twice, once on the kernels and once inside
``kernels.references()``, and must give the same records (ids, indices and flags exactly, floats to
1e-9 relative) and byte-identical MOTChallenge rows (their first frames here; ``benchmarks/kernel_parity.py``
whole sequences).
"""

import numpy as np
import pytest

from benchmarks.kernel_parity import record_differences, run_sequence
from tracker import pair_kernels


def _boxes(rng: np.random.Generator, k: int) -> np.ndarray:
    lo = rng.uniform(0, 400, (k, 2))
    return np.hstack([lo, lo + rng.uniform(10, 150, (k, 2))])


@pytest.mark.parametrize("n, m", [(0, 4), (4, 0), (1, 1), (12, 9), (80, 70)])  # 80 x 70 passes costs.SPARSE_PAIRS
@pytest.mark.parametrize("buffer, height", [(0.0, False), (0.5, False), (0.0, True), (0.3, True)])
def test_iou_block_equals_the_reference(n, m, buffer, height):
    rng = np.random.default_rng(7 * n + m)
    a, b = _boxes(rng, n), _boxes(rng, m)
    iou, similar = pair_kernels.iou_block(a, b, buffer, height)
    ref_iou, ref_similar = pair_kernels.iou_block_reference(a, b, buffer, height)
    np.testing.assert_allclose(iou, ref_iou, rtol=1e-12, atol=0)
    np.testing.assert_allclose(similar, ref_similar, rtol=1e-12, atol=0)
    if n * m > 100:
        assert (iou > 0).any() and (iou == 0).any()  # overlapping and apart pairs both met


def _covariances(rng: np.random.Generator, k: int, d: int) -> np.ndarray:
    L = rng.normal(size=(k, d, d))
    return L @ np.swapaxes(L, 1, 2) + 0.1 * np.eye(d)


@pytest.mark.parametrize("d", [2, 3, 4])
def test_mahalanobis_block_equals_the_reference_on_the_pairs_asked(d):
    rng = np.random.default_rng(d)
    n, m = 15, 11
    mean, z = rng.normal(size=(n, d)), rng.normal(size=(m, d))
    P, R = _covariances(rng, n, d), _covariances(rng, m, d)
    todo = rng.random((n, m)) < 0.6
    d2, logdet = pair_kernels.mahalanobis_block(mean, P, z, R, todo)
    ref_d2, ref_logdet = pair_kernels.mahalanobis_block_reference(mean, P, z, R, todo)
    np.testing.assert_allclose(d2, ref_d2, rtol=1e-9)
    np.testing.assert_allclose(logdet, ref_logdet, rtol=1e-9, atol=1e-12)
    assert np.isinf(d2[~todo]).all() and (logdet[~todo] == 0).all() and np.isfinite(d2[todo]).all()


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("terms", ["image", "metric", "all"])
def test_cost_and_gate_equals_the_reference(seed, terms):
    """The hybrid cost and gate, with the metric part (distances far inside, near and past the gate, and pairs
    left infinitely far), the score gap, the heading and the speed floor each on or off."""
    rng = np.random.default_rng(seed)
    n, m = 9, 13
    iou = np.where(rng.random((n, m)) < 0.3, 0.0, rng.uniform(0, 1, (n, m)))
    similar = iou * rng.uniform(0.5, 1.0, (n, m))
    kw = {}
    if terms in ("metric", "all"):
        d2 = np.where(rng.random((n, m)) < 0.2, np.inf, rng.uniform(0, 30, (n, m)))
        logdet = rng.uniform(-8, 3, (n, m))
        kw.update(metric=(d2, logdet, rng.random((n, m)) < 0.7), min_iou=0.2, veto_iou=0.5, weight=0.8, gate=10.0)
    if terms == "all":  # each track its own veto overlap (a manoeuvring track's is lower)
        kw.update(veto_iou=rng.uniform(0.3, 0.6, n))
        kw.update(score_gap=rng.uniform(0, 0.5, (n, m)), score_weight=1.0, agreement=rng.uniform(-0.5, 0.5, (n, m)),
                  det_scores=rng.uniform(0.1, 1, m), direction_weight=0.25, speed=rng.uniform(0, 0.06, n), min_speed=0.03)
    terms = pair_kernels.PairTerms(**kw)
    cost, allowed = pair_kernels.cost_and_gate(iou, similar, 0.2, terms)
    ref_cost, ref_allowed = pair_kernels.cost_and_gate_reference(iou, similar, 0.2, terms)
    np.testing.assert_allclose(cost, ref_cost, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(allowed, ref_allowed)
    assert allowed.any() and not allowed.all()


#: frames of each sequence compared (the suite's time; ``benchmarks/kernel_parity.py`` compares whole sequences)
FRAMES = 250


@pytest.mark.parametrize("seq", [("MOT15", "train", "PETS09-S2L1"), ("MOT17", "train", "MOT17-09-FRCNN"),
                                 ("MOT20", "test", "MOT20-07"), ("DanceTrack", "val", "dancetrack0004"),
                                 ("MOT15", "train", "ETH-Pedcross2")])
def test_a_whole_run_on_the_kernels_equals_the_references(seq, shared):
    """PETS09 (a still camera), MOT17-09 (image motion from gmc.txt: the ground warp), MOT20-07 (a crowd),
    dancetrack0004 (every stage busy) and ETH-Pedcross2 (a walking camera: the motion read off the tracks)."""
    folder = shared("data", *seq)
    ours, ours_rows, _ = run_sequence(folder, reference=False, frames=FRAMES)
    ref, ref_rows, _ = run_sequence(folder, reference=True, frames=FRAMES)
    assert len(ours) == len(ref) == FRAMES and len(ours_rows) > 100
    for a, b in zip(ours, ref):
        assert record_differences(a, b) == [], f"{seq[-1]} frame {a.frame}"
    assert ours_rows == ref_rows
    assert any(s.cost.size for r in ours for s in r.stages[1:])  # the later stages had pairs to score too


def test_every_kernel_a_run_uses_compiles_once(tmp_path):
    """Each kernel is compiled for one signature: a read-only view among its arguments (a single track's veto,
    broadcast) made numba compile ``cost_and_gate`` a second time, half a second of a fresh install's first run."""
    import json
    import subprocess
    import sys

    code = f"""
import json
from sort3d_viz.cli import app
from tracker import direction, imm, input_check, kalman, pair_kernels, sort_assignment_kernels, sort_kernels
app(["run", "synthetic:crossing", "-t", "sort2d,depth", "--no-images", "--no-depth", "-o", {str(tmp_path / "x.rrd")!r}],
    standalone_mode=False)
print(json.dumps({{f"{{m.__name__}}.{{name}}": len(k.signatures) for m in (direction, imm, input_check, kalman, pair_kernels, sort_assignment_kernels, sort_kernels)
                  for name, k in (m._kernels._kernels or {{}}).items()}}))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    compiled = json.loads(done.stdout.strip().splitlines()[-1])
    assert "tracker.pair_kernels.cost_and_gate" in compiled and "tracker.sort_kernels.predict" in compiled, compiled
    assert "tracker.input_check.fit" in compiled and "tracker.sort_assignment_kernels.shortcut" in compiled, compiled
    assert {name: n for name, n in compiled.items() if n != 1} == {}
