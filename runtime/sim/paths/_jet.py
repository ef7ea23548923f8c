"""Truncated Taylor-series ("jet") arithmetic: coefficients along axis 0.

Products, quotients, square roots and derivatives of series, to differentiate the
curvature of the waypoint spline in ``s`` exactly to the order the controller needs;
and the Frenet-Serret series of a point about a node (:func:`frenet_coefficients`),
which the table paths and ``runtime.sim.geometry``'s jet tables evaluate.
"""

from __future__ import annotations

import numpy as np


def _jet_mul(a, b):
    """Product of truncated Taylor series (coefficients along axis 0)."""
    n = min(len(a), len(b))
    return np.array([sum(a[j] * b[k - j] for j in range(k + 1)) for k in range(n)])


def _jet_div(a, b):
    n = min(len(a), len(b))
    c = []
    for k in range(n):
        c.append((a[k] - sum(b[j] * c[k - j] for j in range(1, k + 1))) / b[0])
    return np.array(c)


def _jet_sqrt(a):
    c = [np.sqrt(a[0])]
    for k in range(1, len(a)):
        c.append((a[k] - sum(c[j] * c[k - j] for j in range(1, k))) / (2 * c[0]))
    return np.array(c)


def _jet_deriv(a):
    return np.array([(k + 1) * a[k + 1] for k in range(len(a) - 1)])


def frenet_coefficients(k: np.ndarray) -> np.ndarray:
    """Taylor coefficients of the point about a node, along T (a3, a4, a5) and N (b2..b5),
    from the curvature jets ``k`` (one row per node: curv and its first three
    derivatives): ``Q(s_i + e) - Q_i = T a(e) + N b(e)`` with ``a = e + a3 e^3 + a4 e^4 +
    a5 e^5`` and ``b = b2 e^2 + ... + b5 e^5``, from ``Q' = T``, ``T' = k N``, ``N' = -k T``."""
    k0, k1, k2, k3 = np.asarray(k, dtype=float).T
    return np.column_stack([-k0**2 / 6, -k0 * k1 / 8, -(4 * k0 * k2 + 3 * k1**2 - k0**4) / 120,
                            k0 / 2, k1 / 6, (k2 - k0**3) / 24, (k3 - 6 * k0**2 * k1) / 120])
