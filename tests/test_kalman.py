"""The batched filter must give filterpy's numbers, track for track."""

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from benchmarks.filterpy_filter import PerTrackFilterpy
from tracker import kalman, make_tracker
from tracker.depth import DepthModel
from tracker.sort2d import Sort2DModel
from tracker.tracker import Measurement
from tracker.view import NO_VIEW

from .walkers import walking_descriptors


def _filterpy(model, x0, P0):
    kf = KalmanFilter(dim_x=model.motion.dim_x, dim_z=model.motion.dim_z)
    kf.F, kf.H = model.motion.F.copy(), model.motion.H.copy()
    kf.x = x0.reshape(-1, 1).copy()
    kf.P = P0.copy()
    return kf


def test_batched_filter_equals_filterpy_over_long_sequences():
    rng = np.random.default_rng(7)
    model = Sort2DModel()
    n_tracks, steps = 12, 300
    z0 = np.column_stack([rng.uniform(0, 700, n_tracks), rng.uniform(0, 500, n_tracks), rng.uniform(800, 9000, n_tracks), rng.uniform(0.3, 0.6, n_tracks)])
    x, P = model.initiate(Measurement(z0, model.motion.R), np.arange(n_tracks))
    refs = [_filterpy(model, x[i], P[i]) for i in range(n_tracks)]
    for ref in refs:
        ref.Q, ref.R = model.motion.Q.copy(), model.motion.R.copy()
    for step in range(steps):
        x, P = kalman.predict(x, P, model.motion.F, model.motion.Q)
        for ref in refs:
            ref.predict()
        observed = rng.random(n_tracks) < 0.7  # some tracks coast
        rows = np.flatnonzero(observed)
        z = x[rows, :4] + rng.normal(0, [2, 2, 50, 0.02], (len(rows), 4))
        x[rows], P[rows] = kalman.update(x[rows], P[rows], z, model.motion.H, model.motion.R)
        for k, i in enumerate(rows):
            refs[i].update(z[k].reshape(-1, 1))
        for i, ref in enumerate(refs):
            np.testing.assert_allclose(x[i], ref.x[:, 0], rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(P[i], ref.P, rtol=1e-9, atol=1e-9)


def test_per_track_noise_matches_filterpy():
    """The depth model's noise differs per track and per detection (size-scaled pixels carried into
    metres, white-noise acceleration); still filterpy's numbers."""
    rng = np.random.default_rng(3)
    model = DepthModel()
    n = 6

    def descriptors(u, v, h, z):
        w = 0.4 * h
        return np.column_stack([u - w / 2, v - h / 2, z - 0.2, u + w / 2, v + h / 2, z + 0.2, np.full(len(u), 0.9)])

    u, v, h, z = rng.uniform(100, 600, n), rng.uniform(100, 400, n), rng.uniform(60, 250, n), rng.uniform(3, 20, n)
    x, P = model.initiate(model.measure(descriptors(u, v, h, z), NO_VIEW), np.arange(n))
    refs = [_filterpy(model, x[i], P[i]) for i in range(n)]
    for _ in range(100):
        Q = model.process_noise(x)
        x, P = kalman.predict(x, P, model.motion.F, Q)
        for i, ref in enumerate(refs):
            ref.predict(Q=Q[i])
        u, v = x[:, 0] + rng.normal(0, 3, n), x[:, 1] + rng.normal(0, 3, n)
        meas = model.measure(descriptors(u, v, np.maximum(x[:, 3], 20) + rng.normal(0, 3, n), np.maximum(z + rng.normal(0, 0.3, n), 1.0)), NO_VIEW)
        assert meas.R.shape == (n, model.motion.dim_z, model.motion.dim_z) and (meas.R[:, 4:, 4:] != 0).any()
        x, P = kalman.update(x, P, meas.z, model.motion.H, meas.R)
        for i, ref in enumerate(refs):
            ref.update(meas.z[i].reshape(-1, 1), R=meas.R[i])
    for i, ref in enumerate(refs):
        np.testing.assert_allclose(x[i], ref.x[:, 0], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(P[i], ref.P, rtol=1e-9, atol=1e-9)


def test_mahalanobis_matches_direct_formula():
    rng = np.random.default_rng(1)
    mean = rng.normal(size=(4, 3))
    A = rng.normal(size=(4, 3, 3))
    S = A @ np.swapaxes(A, 1, 2) + 0.5 * np.eye(3)
    z = rng.normal(size=(5, 3))
    d2 = kalman.mahalanobis_sq(z, mean, S)
    for i in range(4):
        for j in range(5):
            diff = z[j] - mean[i]
            assert abs(d2[i, j] - diff @ np.linalg.inv(S[i]) @ diff) < 1e-9


@pytest.mark.parametrize("name", ["depth", "sort2d", "iou3d", "euclid3d"])
def test_every_tracker_gives_the_same_tracks_with_per_track_filterpy_filters(name):
    # The filter is swappable: the same tracker with one filterpy filter per track must agree.
    frames = walking_descriptors(60, 60, seed=2)
    batched, per_track = make_tracker(name), make_tracker(name, kalman_filter=PerTrackFilterpy())
    rows = 0
    for k, d in enumerate(frames, 1):
        a, b = batched.step(d, frame=k), per_track.step(d, frame=k)
        np.testing.assert_array_equal(a.output_ids, b.output_ids, err_msg=f"frame {k}")
        np.testing.assert_allclose(a.predicted_covariances, b.predicted_covariances, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(a.output_boxes, b.output_boxes, rtol=1e-9, atol=1e-9, equal_nan=True)
        rows += len(a.output_ids)
    assert rows > 300


@pytest.mark.parametrize("n_tracks", [1, 3, 40])
@pytest.mark.parametrize("shared_noise", [True, False])
def test_the_compiled_update_equals_the_numpy_reference(n_tracks, shared_noise):
    """The selection-H update kernel against ``update_reference``: states and covariances to 1e-9, shared
    ``(m, m)`` or per-track ``(N, m, m)`` noise, and a large unobserved variance (a NaN component's stand-in)."""
    rng = np.random.default_rng(n_tracks)
    n, m = 12, 6
    L = rng.normal(size=(n_tracks, n, n))
    P = L @ np.swapaxes(L, 1, 2) + np.eye(n)
    x, z = rng.normal(size=(n_tracks, n)), rng.normal(size=(n_tracks, m))
    B = rng.normal(size=(m, m)) if shared_noise else rng.normal(size=(n_tracks, m, m))
    R = B @ np.swapaxes(B, -1, -2) + np.eye(m)
    if not shared_noise:
        R[0, 4, :], R[0, :, 4], R[0, 4, 4] = 0.0, 0.0, kalman.UNOBSERVED_VAR
    H = np.eye(m, n)
    H.flags.writeable = False
    x1, P1 = kalman.update(x, P, z, H, R)
    x0, P0 = kalman.update_reference(x, P, z, H, R)
    np.testing.assert_allclose(x1, x0, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(P1, P0, rtol=1e-9, atol=1e-9)
    assert not np.allclose(x1, x)  # the measurement moved the states


def test_an_innovation_covariance_that_is_not_positive_definite_takes_the_reference():
    """The kernel's Cholesky factor needs ``S = P[:m, :m] + R`` positive definite; where it is not (a covariance
    gone indefinite), the update gives what ``update_reference``'s inverse gives rather than NaN."""
    n, m = 8, 4
    P = np.broadcast_to(np.eye(n), (2, n, n)).copy()
    P[1, 0, 1] = P[1, 1, 0] = 3.0  # symmetric, invertible, indefinite: S[:2, :2] = [[1.5, 3], [3, 1.5]]
    x, z = np.zeros((2, n)), np.ones((2, m))
    H, R = np.eye(m, n), 0.5 * np.eye(m)
    x1, P1 = kalman.update(x, P, z, H, R)
    x0, P0 = kalman.update_reference(x, P, z, H, R)
    assert np.isfinite(x1).all() and np.isfinite(P1).all()
    np.testing.assert_allclose(x1, x0, rtol=1e-12)
    np.testing.assert_allclose(P1, P0, rtol=1e-12)
