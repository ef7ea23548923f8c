"""The closed loop's projection on a :class:`~runtime.sim.paths.TabulatedPath`, as one closure.

Every RK4 stage projects the pose: the closure binds the table and the constants to
locals, caches the nearest node's row, and runs Newton on its Frenet-Serret Taylor
series; anything unusual (no warm start, a non-finite pose, a jump of more than R/2
along the path, the end of an open path, no convergence) goes to the table's exact
``_slow_project``, which also keeps the branch.
"""

from __future__ import annotations

import math

from runtime.sim.paths._projection import PROJECTION_TOL

_TWO_PI = 2 * math.pi


def make_fast_project(table):
    """The closed loop's projection as one closure over locals (no attribute lookups
    per call): Newton from ``s_guess`` on the cached nearest node's Taylor series."""
    h, n, L, closed, turn, R = table._h, table._n, table._L, table._closed, table._turn, table.R
    flat = table._flat_nodes
    cos, sin, floor, remainder, isfinite = math.cos, math.sin, math.floor, math.remainder, \
        math.isfinite
    cache = [None, None]  # key, row
    slow = table._slow_project

    def project(x, y, psi, s_guess=None):
        if s_guess is None or not (isfinite(x) and isfinite(y) and isfinite(psi)):
            return slow(x, y, psi, s_guess)
        tol = PROJECTION_TOL * max(1.0, abs(x) + abs(y))
        s = s_guess
        for _ in range(12):
            if closed:
                lap = floor(s / L)
                j = round((s - lap * L) / h)
            else:
                lap = 0
                j = round(s / h)
                if j < 0 or j > n:
                    return slow(x, y, psi, s_guess)
            key = j + lap * (n + 1)
            if key == cache[0]:
                row = cache[1]
            else:
                row = tuple(flat[17 * j:17 * j + 17])
                if lap:
                    row = (row[0] + lap * L, *row[1:5], row[5] + lap * turn, *row[6:])
                cache[0], cache[1] = key, row
            (sj, qx, qy, tx, ty, phi, k0, k1, k2, k3,
             a3, a4, a5, b2, b3, b4, b5) = row
            e = s - sj
            e2 = e * e
            a = e + e2 * e * (a3 + e * (a4 + e * a5))
            b = e2 * (b2 + e * (b3 + e * (b4 + e * b5)))
            ph = phi + e * (k0 + e * (k1 / 2 + e * (k2 / 6 + e * k3 / 24)))
            c, sn = cos(ph), sin(ph)
            ex = x - (qx + a * tx - b * ty)
            ey = y - (qy + a * ty + b * tx)
            g = ex * c + ey * sn
            d = -ex * sn + ey * c
            if abs(g) <= tol:
                if not abs(d) < R or abs(s - s_guess) > 0.5 * R or (
                        not closed and not 0.0 <= s <= L):
                    return slow(x, y, psi, s_guess)
                return s, d, remainder(psi - ph, _TWO_PI)
            slope = 1.0 - (k0 + e * (k1 + e * (k2 / 2 + e * k3 / 6))) * d
            s += g / slope if slope > 0.2 else g
        return slow(x, y, psi, s_guess)

    return project

