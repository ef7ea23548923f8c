"""The natural quintic spline through waypoints (chord-length knots, C^4)."""

from __future__ import annotations

import math

import numpy as np

_DEG = 5
# _BINOM[k, m] = C(m, k): Taylor coefficient k at tau0 of tau**m is C(m, k) tau0**(m-k).
_BINOM = np.array([[math.comb(m, k) for m in range(_DEG + 1)] for k in range(_DEG + 1)],
                  dtype=float)
_SHIFT = np.maximum(np.arange(_DEG + 1)[None, :] - np.arange(_DEG + 1)[:, None], 0)
# _FALLING[j, k] = k! / (k - j)!: j-th derivative of tau**k at tau = 1.
_FALLING = np.array([[math.perm(k, j) for k in range(_DEG + 1)] for j in range(_DEG + 1)],
                    dtype=float)


def _quintic_through(points: np.ndarray) -> np.ndarray:
    """Natural quintic spline through ``points``, chord-length knots.

    C^4 at the waypoints (so curv, curv', curv'' are continuous) and
    ``r''' = r'''' = 0`` at both ends (the quintic analogue of the natural cubic:
    it minimizes the integral of ``|r'''|^2``).  Returns coefficients
    ``c[segment, k, xy]`` of the local polynomial in ``tau`` in [0, 1].
    """
    h = np.hypot(*np.diff(points, axis=0).T)
    ns = len(h)
    A = np.zeros((6 * ns, 6 * ns))
    rhs = np.zeros((6 * ns, 2))
    row = 0

    def put(seg, weights):
        A[row, 6 * seg:6 * seg + 6] += weights

    for i in range(ns):
        put(i, _FALLING[0] * (np.arange(6) == 0))
        rhs[row] = points[i]
        row += 1
        put(i, np.ones(6))
        rhs[row] = points[i + 1]
        row += 1
    for i in range(1, ns):
        for j in range(1, 5):  # d^j r / dt^j continuous, scaled by h_i^j
            put(i - 1, (h[i] / h[i - 1]) ** j * _FALLING[j])
            put(i, -math.factorial(j) * (np.arange(6) == j))
            row += 1
    for j in (3, 4):
        put(0, math.factorial(j) * (np.arange(6) == j))
        row += 1
        put(ns - 1, _FALLING[j])
        row += 1
    return np.linalg.solve(A, rhs).reshape(ns, 6, 2)
