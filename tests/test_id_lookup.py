"""``among`` is ``np.isin`` for a frame's ids: the same answer at every size, empty sides included."""

import numpy as np
import pytest

from sort3d_viz.id_lookup import PAIRWISE_LIMIT, among


@pytest.mark.parametrize("n, m", [(0, 0), (0, 5), (5, 0), (12, 7), (300, 200)])  # the last passes PAIRWISE_LIMIT
def test_among_answers_as_isin(n, m):
    rng = np.random.default_rng(n + m)
    values, pool = rng.integers(0, 40, n), rng.integers(0, 40, m)
    got = among(values, pool)
    np.testing.assert_array_equal(got, np.isin(values, pool))
    assert got.dtype == bool and got.shape == (n,)
    if n * m:
        assert got.any() and (n * m > PAIRWISE_LIMIT or not got.all() or set(values) <= set(pool))


def test_among_takes_lists():
    assert among(np.array([1, 2, 3]), []).tolist() == [False, False, False]
    assert among(np.array([1, 2, 3]), [3, 1]).tolist() == [True, False, True]
