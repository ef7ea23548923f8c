"""Shared pieces of the path geometry: the quadrature rule, angle wrapping, argument checks."""

from __future__ import annotations

import math

import numpy as np

# Gauss-Legendre rule on [0, 1]; 16 nodes integrate polynomials of degree 31
# exactly, and the smooth integrands here (speed of a quintic, cos/sin of a
# slowly turning heading) to rounding on the short intervals they are used on.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_GL_X = (_GL_X + 1.0) / 2.0
_GL_W = _GL_W / 2.0


def wrap_angle(angle):
    """Wrap an angle (scalar or array) into (-pi, pi]."""
    return math.pi - np.mod(math.pi - np.asarray(angle, dtype=float), 2 * math.pi)


def _finite_point(name: str, value) -> tuple[float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}={value!r}: must be a finite (x, y) pair")
    return (float(arr[0]), float(arr[1]))


def _scalar(values):
    """Return numpy scalars for 0-d results, arrays otherwise."""
    return values[()] if np.ndim(values) == 0 else values
