"""The depth tracker's adaptive acceleration noise: confident matches that fit worse than the model says make
it grow, and it returns to the model's own when they fit again."""

from __future__ import annotations

import numpy as np

from tracker.costs import chi2_quantile
from tracker.depth_config import DepthConfig
from tracker.depth_noise import MotionNoise

STATE = 2 * (4 + 2)  # [u, v, w, h, x, y] and their velocities
METRIC = np.ix_([4, 5, 10, 11], [4, 5, 10, 11])


def test_the_acceleration_grows_with_metric_misfit_and_returns_to_the_model():
    noise = MotionNoise(DepthConfig(), 2, 6, STATE)
    x = np.zeros((1, STATE))
    x[0, 2:4] = [50.0, 100.0]
    before = noise.process(x)[0]
    noise.adapt(np.full(20, 10 * chi2_quantile(0.5, 2)))  # positions ten times further off than predicted
    assert noise.scale > 10
    grown = noise.process(x)[0]
    np.testing.assert_allclose(grown[METRIC], noise.scale * before[METRIC])
    np.testing.assert_array_equal(np.diag(grown)[:4], np.diag(before)[:4])  # the image part is not the acceleration's
    noise.adapt(np.full(2000, 0.01))
    assert noise.scale == 1.0
    noise.adapt(np.full(50, 1e9))  # however far off, at most max_noise_scale
    assert noise.scale == DepthConfig().max_noise_scale
