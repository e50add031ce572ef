"""The compiled ground warp against its numpy reference: the same states and covariances, track by track."""

import numpy as np
import pytest

from tracker.ground_warp import warp_ground, warp_ground_reference
from tracker.view import GroundPlane


def _ground(pitch_deg: float = 8.0, height: float = 2.5, f: float = 1000.0) -> GroundPlane:
    """A camera ``height`` m above the ground, pitched down, looking along world y (the homography K [r1 r2 t])."""
    p = np.radians(pitch_deg)
    R = np.array([[1.0, 0.0, 0.0], [0.0, -np.sin(p), -np.cos(p)], [0.0, np.cos(p), -np.sin(p)]])
    t = -R @ np.array([0.0, 0.0, height])
    K = np.array([[f, 0.0, 960.0], [0.0, f, 540.0], [0.0, 0.0, 1.0]])
    return GroundPlane.from_camera(K, np.column_stack([R, t]))


def _states(n: int, rng: np.random.Generator, dim: int = 12) -> tuple[np.ndarray, np.ndarray]:
    x = rng.normal(size=(n, dim))
    x[:, 4] = rng.uniform(-6, 6, n)  # ground x, metres
    x[:, 5] = rng.uniform(2, 40, n)  # ground y: in front of the camera
    L = rng.normal(size=(n, dim, dim))
    P = L @ np.swapaxes(L, 1, 2) + np.eye(dim)
    return x, P


@pytest.mark.parametrize("seed", range(5))
def test_the_kernel_moves_every_track_as_the_reference_does(seed):
    rng = np.random.default_rng(seed)
    x, P = _states(40, rng)
    x[3, 5] = -5.0  # behind the camera: left as it was
    ground = _ground()
    angle = rng.normal(scale=0.01)
    A = (1 + rng.normal(scale=0.01)) * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    t = rng.normal(scale=15.0, size=2)
    rows = np.flatnonzero(rng.random(40) < 0.8)
    x_ref, P_ref = warp_ground_reference(x, P, rows, ground, A, t, 4, 10)
    x_new, P_new = warp_ground(x, P, rows, ground, A, t, 4, 10)
    np.testing.assert_allclose(x_new, x_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(P_new, P_ref, rtol=1e-9, atol=1e-12)
    moved = ~np.isclose(x_ref[:, 4], x[:, 4], rtol=0, atol=1e-12)
    assert moved.sum() >= len(rows) - 2  # the warp did something: most rows moved
    assert not moved[np.setdiff1d(np.arange(40), rows)].any() and not moved[3]
    np.testing.assert_array_equal(x_new[3], x[3])


def test_a_still_camera_leaves_every_state_where_it_was():
    x, P = _states(10, np.random.default_rng(7))
    x_new, P_new = warp_ground(x, P, np.arange(10), _ground(), np.eye(2), np.zeros(2), 4, 10)
    np.testing.assert_allclose(x_new, x, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(P_new, P, rtol=1e-12, atol=1e-9)
