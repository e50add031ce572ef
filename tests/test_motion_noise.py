"""The depth tracker's adaptive noise: confident matches that fit worse than the model says make the acceleration
noise (their metric positions) and the image measurement noise (their boxes) grow, and each returns to the
model's own when they fit again."""

from __future__ import annotations

import numpy as np

from tracker import make_tracker
from tracker.costs import chi2_quantile
from tracker.depth_config import DepthConfig
from tracker.depth_noise import MotionNoise
from tracker.view import NO_VIEW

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


def test_the_image_measurement_noise_follows_each_frames_median_misfit_within_its_bounds():
    c = DepthConfig()
    noise = MotionNoise(c, 2, 6, STATE)
    expected = chi2_quantile(0.5, 4)
    noise.adapt_measurement(np.full(6, expected))  # boxes that fit as the model says: nothing changes
    assert noise.measurement_scale == 1.0
    noise.adapt_measurement(np.array([0.1, 0.2, 4 * expected, 4 * expected, 4 * expected]))  # the median decides
    assert noise.measurement_scale == (4.0 ** c.measurement_noise_adaptation)
    noise.adapt_measurement(np.full(c.measurement_noise_min_matches - 1, 100 * expected))  # too few to say
    assert noise.measurement_scale == 4.0 ** c.measurement_noise_adaptation
    for _ in range(50):
        noise.adapt_measurement(np.full(8, 100 * expected))
    assert noise.measurement_scale == c.max_measurement_noise_scale
    for _ in range(200):
        noise.adapt_measurement(np.full(8, 0.01 * expected))  # boxes that fit far better: back to, never below, 1
    assert noise.measurement_scale == 1.0
    assert noise.scale == 1.0  # the acceleration noise is the metric positions' alone


def test_a_tracker_on_jittering_boxes_smooths_them_more_and_its_record_says_so():
    """Boxes jittering four times more than the configured noise: the scale grows (the debugger plots it) and the
    measurement noise handed to the filter grows with it; boxes that fit leave the tracker as configured."""
    rng = np.random.default_rng(0)
    truth = np.array([[100.0 + 150 * i, 100.0, np.nan, 180.0 + 150 * i, 300.0, np.nan, 0.9] for i in range(6)])

    def run(jitter: float) -> tuple[list[float], object]:
        t = make_tracker("depth", use_depth=False)
        scales = []
        for f in range(1, 60):
            d = truth.copy()
            d[:, [0, 1, 3, 4]] += rng.normal(0.0, jitter, (6, 4))
            rec = t.step(d, frame=f)
            scales.append(rec.diagnostics["measurement_noise_scale"])
        return scales, t

    still, _ = run(0.0)
    assert still == [1.0] * len(still)
    shaky, t = run(12.0)  # std_position is 1/20 of the box: 4 px across, 10 px up; these move 12 px
    assert shaky[-1] > 2.0 and shaky[-1] <= DepthConfig().max_measurement_noise_scale
    scale = t.model.noise.measurement_scale
    R = t.model.measure(truth, NO_VIEW).R
    w, h = truth[0, 3] - truth[0, 0], truth[0, 4] - truth[0, 1]
    np.testing.assert_allclose(np.diag(R[0])[:4], (DepthConfig().std_position * np.array([w, h, w, h])) ** 2 * scale)
