"""Ground positions carried along with the image motion: a compiled kernel and the numpy reference it equals.

A track on the ground plane moves with the camera as UCMCTrack moves it: its feet are projected into
the previous image, warped by the frame's image motion, and located on the ground again; its velocity
and the covariance of position and velocity go through the Jacobian of that map. The reference does it
in batched numpy calls; at the few dozen tracks of a frame their overhead is the cost (148-183 us a call
at 10-40 tracks, against 4-9 us compiled), so the kernel does the same arithmetic track by track, in closed
form, compiled by numba and cached on disk. ``tests/test_ground_warp.py`` holds the two equal.
"""

from __future__ import annotations

import numpy as np

from .kernels import LazyKernels, jit, use_reference
from .view import GroundPlane



def warp_ground(x: np.ndarray, P: np.ndarray, rows: np.ndarray, ground: GroundPlane, A: np.ndarray, t: np.ndarray,
                m: int, vm: int) -> tuple[np.ndarray, np.ndarray]:
    """States ``x`` (N, n) and covariances ``P`` (N, n, n) with the ground positions of ``rows`` (at state
    indices ``m, m+1``, velocities ``vm, vm+1``) moved by the image motion ``A`` (2, 2), ``t`` (2,): new arrays.
    A track whose feet leave the visible ground (at or above the horizon, behind the camera) stays as it was."""
    if use_reference():
        return warp_ground_reference(x, P, rows, ground, A, t, m, vm)
    x, P = np.array(x, dtype=float, order="C"), np.array(P, dtype=float, order="C")  # the caller's arrays stay as they were
    _kernels["warp"](x, P, np.ascontiguousarray(rows, dtype=np.int64), ground.to_image, ground.from_image,
            np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(t, dtype=float), m, vm)
    return x, P


def warp_ground_reference(x: np.ndarray, P: np.ndarray, rows: np.ndarray, ground: GroundPlane, A: np.ndarray, t: np.ndarray,
                          m: int, vm: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`warp_ground` in batched numpy: the reference the kernel is held to."""
    pos, vel = slice(m, m + 2), slice(vm, vm + 2)
    xy = x[rows][:, pos]
    uv, depth, J_old = ground.project_with_jacobian(xy)
    uv2 = uv @ A.T + t
    new, ok = ground.locate_points(uv2[:, 0], uv2[:, 1])
    ok &= np.isfinite(uv).all(axis=1) & (depth > 0)
    rows = rows[ok]
    if len(rows) == 0:
        return x, P
    J = np.linalg.inv(ground.project_jacobian(new[ok])) @ A[None] @ J_old[ok]  # d(new)/d(old)
    x = x.copy()
    x[rows, vel] = np.einsum("nij,nj->ni", J, x[rows, vel])
    x[rows, pos] = new[ok]
    # P' = T P T^T with T the identity but J on the positions and on their velocities: only those rows
    # and columns change, so the product is taken on them alone (the same sums, without the zeros)
    warped = np.r_[pos, vel]
    B = np.zeros((len(rows), 4, 4))
    B[:, :2, :2] = J
    B[:, 2:, 2:] = J
    moved = P[rows]
    moved[:, warped, :] = B @ moved[:, warped, :]
    moved[:, :, warped] = moved[:, :, warped] @ np.swapaxes(B, 1, 2)
    P = P.copy()
    P[rows] = moved
    return x, P


def _compile():
    """The kernel: for each row, the reference's arithmetic on 2x2 blocks, in place."""
    @jit()
    def kernel(x, P, rows, H, Hi, A, t, m, vm):  # pragma: no cover  (compiled; the reference is what coverage reads)
        n = x.shape[1]
        for r in rows:
            X, Y = x[r, m], x[r, m + 1]
            p0 = H[0, 0] * X + H[0, 1] * Y + H[0, 2]
            p1 = H[1, 0] * X + H[1, 1] * Y + H[1, 2]
            w = H[2, 0] * X + H[2, 1] * Y + H[2, 2]
            u, v = p0 / w, p1 / w
            if not (np.isfinite(u) and np.isfinite(v) and w > 0):
                continue
            w2 = w * w
            j00, j01 = (H[0, 0] * w - p0 * H[2, 0]) / w2, (H[0, 1] * w - p0 * H[2, 1]) / w2
            j10, j11 = (H[1, 0] * w - p1 * H[2, 0]) / w2, (H[1, 1] * w - p1 * H[2, 1]) / w2
            u2 = u * A[0, 0] + v * A[0, 1] + t[0]
            v2 = u * A[1, 0] + v * A[1, 1] + t[1]
            b0 = Hi[0, 0] * u2 + Hi[0, 1] * v2 + Hi[0, 2]
            b1 = Hi[1, 0] * u2 + Hi[1, 1] * v2 + Hi[1, 2]
            b2 = Hi[2, 0] * u2 + Hi[2, 1] * v2 + Hi[2, 2]
            g = 1.0 / b2
            nx, ny = b0 * g, b1 * g
            if not np.isfinite(g) or nx * H[2, 0] + ny * H[2, 1] + H[2, 2] <= 0:
                continue
            # the projection's Jacobian at the new point, inverted
            q0 = H[0, 0] * nx + H[0, 1] * ny + H[0, 2]
            q1 = H[1, 0] * nx + H[1, 1] * ny + H[1, 2]
            q = H[2, 0] * nx + H[2, 1] * ny + H[2, 2]
            q2 = q * q
            k00, k01 = (H[0, 0] * q - q0 * H[2, 0]) / q2, (H[0, 1] * q - q0 * H[2, 1]) / q2
            k10, k11 = (H[1, 0] * q - q1 * H[2, 0]) / q2, (H[1, 1] * q - q1 * H[2, 1]) / q2
            det = k00 * k11 - k01 * k10  # the 2x2 inverse in closed form, then (K^-1 A) J_old as the reference orders it
            i00, i01, i10, i11 = k11 / det, -k01 / det, -k10 / det, k00 / det
            a00 = i00 * A[0, 0] + i01 * A[1, 0]
            a01 = i00 * A[0, 1] + i01 * A[1, 1]
            a10 = i10 * A[0, 0] + i11 * A[1, 0]
            a11 = i10 * A[0, 1] + i11 * A[1, 1]
            J00, J01 = a00 * j00 + a01 * j10, a00 * j01 + a01 * j11
            J10, J11 = a10 * j00 + a11 * j10, a10 * j01 + a11 * j11
            vx, vy = x[r, vm], x[r, vm + 1]
            x[r, vm] = J00 * vx + J01 * vy
            x[r, vm + 1] = J10 * vx + J11 * vy
            x[r, m], x[r, m + 1] = nx, ny
            # rows of the warped block (positions, velocities), then its columns: B P B^T with B = diag(J, J)
            for a in (m, vm):
                for c in range(n):
                    pa, pb = P[r, a, c], P[r, a + 1, c]
                    P[r, a, c] = J00 * pa + J01 * pb
                    P[r, a + 1, c] = J10 * pa + J11 * pb
            for a in (m, vm):
                for c in range(n):
                    pa, pb = P[r, c, a], P[r, c, a + 1]
                    P[r, c, a] = pa * J00 + pb * J01
                    P[r, c, a + 1] = pa * J10 + pb * J11

    return {"warp": kernel}


#: compiled on first use: numba's import and cache load stay off a start that never warps
_kernels = LazyKernels(_compile)
