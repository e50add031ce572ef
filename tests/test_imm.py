"""Interacting multiple models: the mixing, combination and mode weights, and the tracker that runs them."""


import numpy as np
import pytest

from sort3d_viz.sources.synthetic import SyntheticSource
from sort3d_viz.pipeline import run_tracker
from tracker import imm
from tracker.depth import DepthConfig, DepthModel
from tracker.tracker import Tracker

from .sinks import CallSink


def _random_modes(rng, N=4, r=2, n=3):
    x = rng.normal(size=(N, r, n))
    A = rng.normal(size=(N, r, n, n))
    P = A @ np.swapaxes(A, -1, -2) + np.eye(n)
    mu = rng.dirichlet(np.ones(r), size=N)
    return x, P, mu


def test_mixing_with_no_interchange_keeps_each_mode():
    x, P, mu = _random_modes(np.random.default_rng(0))
    x0, P0, c = imm.mix(x, P, mu, np.eye(2))
    np.testing.assert_allclose(x0, x)
    np.testing.assert_allclose(P0, P)
    np.testing.assert_allclose(c, mu)


def test_mixing_and_combining_follow_the_moment_formulas():
    rng = np.random.default_rng(1)
    x, P, mu = _random_modes(rng, N=1)
    T = np.array([[0.9, 0.1], [0.3, 0.7]])
    x0, P0, c = imm.mix(x, P, mu, T)
    for j in range(2):
        w = mu[0] * T[:, j] / (mu[0] @ T[:, j])
        mean = w @ x[0]
        cov = sum(w[i] * (P[0, i] + np.outer(x[0, i] - mean, x[0, i] - mean)) for i in range(2))
        np.testing.assert_allclose(x0[0, j], mean)
        np.testing.assert_allclose(P0[0, j], cov)
    xc, Pc = imm.combine(x, P, mu)
    mean = mu[0] @ x[0]
    cov = sum(mu[0, i] * (P[0, i] + np.outer(x[0, i] - mean, x[0, i] - mean)) for i in range(2))
    np.testing.assert_allclose(xc[0], mean)
    np.testing.assert_allclose(Pc[0], cov)


def test_the_mode_that_predicted_better_gains_weight():
    prior = np.array([[0.5, 0.5]])
    S = np.repeat(np.eye(2)[None, None], 2, axis=1)
    y = np.array([[[0.1, 0.0], [3.0, 0.0]]])  # mode 0 was close, mode 1 far
    post = imm.mode_probabilities(prior, y, S)
    assert post[0, 0] > 0.9 and np.isclose(post.sum(), 1.0)
    wide = np.stack([np.eye(2), 25 * np.eye(2)])[None]
    big = np.array([[[4.0, 4.0], [4.0, 4.0]]])  # a large innovation: the wide mode explains it
    assert imm.mode_probabilities(prior, big, wide)[0, 1] > 0.9


def _run(model: DepthModel, source: SyntheticSource) -> list:
    records = []
    run_tracker(source, Tracker(model, "depth"), [CallSink(lambda f, d, r: records.append(r))])
    return records


def test_two_identical_modes_track_exactly_as_one_filter():
    src = SyntheticSource("crossing")
    plain = DepthModel(DepthConfig(frame_rate=src.info.fps, manoeuvre_acceleration_std=None))
    twins = DepthModel(DepthConfig(frame_rate=src.info.fps, manoeuvre_acceleration_std=None))
    twins.noise_modes = imm.NoiseModes.two(("a", "b"), 1.0, 0.05, 0.05, 0.5)
    a, b = _run(plain, src), _run(twins, SyntheticSource("crossing"))
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        np.testing.assert_array_equal(ra.output_ids, rb.output_ids)
        np.testing.assert_allclose(ra.output_boxes, rb.output_boxes, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(ra.predicted_means, rb.predicted_means, rtol=1e-9, atol=1e-9)


def test_a_turning_track_moves_to_the_manoeuvring_mode_and_back():
    config = DepthConfig(frame_rate=10.0, position="camera")  # the default's two modes
    tracker = Tracker(DepthModel(config), "depth")
    probs = []
    for k in range(60):
        t = k / 10.0
        # straight along x at 1 m/s, then a sharp turn to z at frame 30, then straight again
        x, z = (t, 6.0) if k < 30 else (3.0, 6.0 + (t - 3.0) * 2.0)
        u, v = 500 + 100 * x / (z / 6.0), 400.0
        d = np.array([[u - 20, v - 60, z - 0.2, u + 20, v + 60, z + 0.2, 0.9]])
        tracker.step(d)
        probs.append(float(tracker.modes.prob[0, 1]))
    assert max(probs[30:36]) > probs[28] + 0.2  # the turn is a manoeuvre
    assert probs[-1] < max(probs[30:36])  # straight again: it settles back


@pytest.mark.parametrize("n_tracks", [1, 20, 70])
def test_the_compiled_mixing_and_combination_equal_the_numpy_references(n_tracks):
    rng = np.random.default_rng(n_tracks)
    r, n = 2, 12
    x = rng.normal(size=(n_tracks, r, n))
    L = rng.normal(size=(n_tracks, r, n, n))
    P = L @ np.swapaxes(L, -1, -2) + np.eye(n)
    mu = rng.dirichlet([1.0, 1.0], n_tracks)
    T = np.array([[0.99, 0.01], [0.05, 0.95]])
    for ours, ref in zip(imm.mix(x, P, mu, T), imm.mix_reference(x, P, mu, T)):
        np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12)
    for ours, ref in zip(imm.combine(x, P, mu), imm.combine_reference(x, P, mu)):
        np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12)
    x0, P0, _ = imm.mix(x, P, mu, T)
    assert not np.allclose(x0, x) and np.allclose(P0, np.swapaxes(P0, -1, -2))  # mixed, and still symmetric


def test_a_track_likelier_manoeuvring_passes_the_ground_veto_at_less_overlap():
    """On the ground plane the metric gate vetoes a pair only below an overlap; that overlap falls with the track's
    predicted probability of manoeuvring (a dancer's kick moves the foot point), never below the stage's own IoU."""
    from tracker.association import Predicted
    from tracker.errors import TrackerInputError

    model = DepthModel(DepthConfig(position="ground"))
    prior = np.array([[1.0, 0.0], [0.75, 0.25], [0.5, 0.5], [0.1, 0.9]])
    n = len(prior)
    pred = Predicted(np.arange(n), np.zeros((n, 1)), np.zeros((n, 1, 1)), np.zeros((n, 6)), np.ones(n, int), np.ones(n, bool),
                     mode_prior=prior)
    rows = np.arange(n)
    np.testing.assert_allclose(model._veto_iou(pred, rows, 0.2), [0.5, 0.45, 0.4, 0.4])
    np.testing.assert_allclose(model._veto_iou(pred, rows[::-1], 0.2), [0.4, 0.4, 0.45, 0.5])
    assert np.all(model._veto_iou(pred, rows, 0.5) == 0.5)  # the low-score stage asks 0.5 of every pair
    assert "0.4 for a track as likely manoeuvring" in model._gate(0.2, None)
    same = DepthModel(DepthConfig(position="ground", metric_veto_max_iou_manoeuvring=None))
    assert same._veto_iou(pred, rows, 0.2) == 0.5 and "manoeuvring" not in same._gate(0.2, None)
    assert DepthModel(DepthConfig(position="camera"))._veto_iou(pred, rows, 0.2) == np.inf  # measured depth vetoes at any overlap
    with pytest.raises(TrackerInputError, match="must not exceed"):
        DepthConfig(metric_veto_max_iou_manoeuvring=0.6)
