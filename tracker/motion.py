"""Constant-velocity motion models built from the names of the measured quantities.

One builder serves every tracker: a 2D box model, a box-plus-ground-position model and a 3D
centroid model differ only in which measured quantities move (get a velocity) and in their noise
levels. The state is laid out as ``[measured..., velocities of the moving ones...]``, as in SORT.
Process noise is either independent per component (SORT, DeepSORT) or a white-noise acceleration
(a physical acceleration spread over position and velocity, as UCMCTrack and AB3DMOT model people).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MotionModel:
    """Linear-Gaussian model x' = F x + w, z = H x + v, with the state's names for debuggers."""

    state_names: tuple[str, ...]
    measurement_names: tuple[str, ...]
    F: np.ndarray
    H: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    P0: np.ndarray

    @property
    def dim_x(self) -> int:
        return len(self.state_names)

    @property
    def dim_z(self) -> int:
        return len(self.measurement_names)

    def index(self, name: str) -> int:
        """Position of a named state component (e.g. ``"z"`` or ``"vz"``)."""
        return self.state_names.index(name)


def constant_velocity(
    measured: Sequence[str],
    moving: Sequence[str],
    *,
    measurement_var: Mapping[str, float],
    process_var: Mapping[str, float],
    initial_var: Mapping[str, float],
    dt: float = 1.0,
    acceleration_var: Mapping[str, float] | None = None,
) -> MotionModel:
    """Build a constant-velocity model; variance maps are keyed by state name (``"u"``, ``"vu"``).

    ``moving`` must be a subset of ``measured``; each moving quantity ``q`` gets a velocity ``vq``.
    A quantity named in ``acceleration_var`` gets white-noise acceleration of that variance
    (per ``dt`` squared) instead of entries in ``process_var``.
    """
    unknown = [m for m in moving if m not in measured]
    if unknown:
        raise ValueError(f"moving quantities {unknown} are not measured")
    names = tuple(measured) + tuple("v" + m for m in moving)
    n, m = len(names), len(measured)
    F = np.eye(n)
    for k, q in enumerate(moving):
        F[measured.index(q), m + k] = dt
    H = np.zeros((m, n))
    H[np.arange(m), np.arange(m)] = 1.0

    def diag(values: Mapping[str, float], keys: Sequence[str]) -> np.ndarray:
        missing = [k for k in keys if k not in values]
        if missing:
            raise ValueError(f"no variance given for {missing}")
        return np.diag([float(values[k]) for k in keys])

    accelerating = dict(acceleration_var or {})
    stray = [q for q in accelerating if q not in moving]
    if stray:
        raise ValueError(f"acceleration noise for {stray}, which do not move")
    independent = [k for k in names if k not in accelerating and k[1:] not in accelerating]
    Q = np.zeros((n, n))
    Q[np.ix_([names.index(k) for k in independent], [names.index(k) for k in independent])] = diag(process_var, independent)
    for q, var in accelerating.items():
        i, j = names.index(q), names.index("v" + q)
        Q[np.ix_([i, j], [i, j])] = acceleration_block(float(var), dt)
    matrices = {"F": F, "H": H, "Q": Q, "R": diag(measurement_var, measured), "P0": diag(initial_var, names)}
    for a in matrices.values():
        a.flags.writeable = False  # a model is fixed once built
    return MotionModel(state_names=names, measurement_names=tuple(measured), **matrices)


def acceleration_block(variance: float | np.ndarray, dt: float = 1.0) -> np.ndarray:
    """Process noise of ``(position, velocity)`` under white-noise acceleration: ``G G^T var`` with ``G = (dt^2/2, dt)``.

    With an array of variances ``(N,)`` the result is ``(N, 2, 2)``.
    """
    g = np.array([0.5 * dt * dt, dt])
    return np.multiply.outer(np.asarray(variance, float), np.outer(g, g))
