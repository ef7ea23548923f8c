"""Truncated Taylor-series ("jet") arithmetic: coefficients along axis 0.

Products, quotients, square roots and derivatives of series, to differentiate the
curvature of the waypoint spline in ``s`` exactly to the order the controller needs.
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
