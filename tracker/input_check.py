"""Whether a frame's descriptors may be tracked as they are: the one test every frame passes through, compiled.

A good frame needs only this answer; a bad one goes on to ``Tracker._validate``'s checks, which find the row
and say what is wrong with it. The numpy reference is :func:`descriptors_fit_reference`;
``tests/test_input_check.py`` holds the kernel equal to it. The fused SORT step, whose whole frame takes about
0.1 ms, runs the kernel (6 microseconds less); the shared loop keeps the reference, since in its millisecond
steps the kernel would save nothing worth its quarter second of compiling on a first run.
"""

from __future__ import annotations

import numpy as np

from .kernels import LazyKernels, jit, use_reference


def descriptors_fit_reference(dets: np.ndarray, uses_depth: bool, bound: float) -> bool:
    """True when every row of ``dets`` (M, 7) has ``x_max > x_min`` and ``y_max > y_min`` within ``±bound`` and,
    for a tracker that uses depth, ``z_min``, ``z_max`` within ``±bound`` with a positive sum; NaN fails every test."""
    lo, hi = dets[:, 0:2], dets[:, 3:5]
    # in few reductions: NaN fails every comparison, and boxes with hi > lo lie within the bound when their
    # largest hi and smallest lo do
    if not ((hi > lo).all() and hi.max() <= bound and lo.min() >= -bound):
        return False
    return not uses_depth or bool(np.abs(dets[:, 2:6:3]).max() <= bound and (dets[:, 2] + dets[:, 5]).min() > 0)


def descriptors_fit(dets: np.ndarray, uses_depth: bool, bound: float) -> bool:
    """:func:`descriptors_fit_reference`, compiled (one call instead of six numpy reductions); ``dets`` C-contiguous."""
    if use_reference() or not dets.flags.c_contiguous:
        return descriptors_fit_reference(dets, uses_depth, bound)
    return _kernels["fit"](dets, uses_depth, bound)


def _compile() -> dict:
    """The kernel: the reference's tests, row by row, stopping at the first that fails."""

    @jit()
    def fit_k(dets, uses_depth, bound):  # pragma: no cover  (compiled; the reference is what coverage reads)
        for j in range(dets.shape[0]):
            for i in range(2):
                lo, hi = dets[j, i], dets[j, 3 + i]
                if not (hi > lo and hi <= bound and lo >= -bound):
                    return False
            if uses_depth:
                z0, z1 = dets[j, 2], dets[j, 5]
                if not (abs(z0) <= bound and abs(z1) <= bound and z0 + z1 > 0):
                    return False
        return True

    return {"fit": fit_k}


_kernels = LazyKernels(_compile)
