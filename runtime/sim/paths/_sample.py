"""A closed test track as x, y points: the shape of ``examples/data/track.csv``."""

from __future__ import annotations

import numpy as np


def sample_track(n: int = 2400, size: float = 40.0, *, seed: int = 7,
                 noise: float = 0.0) -> np.ndarray:
    """``n`` points, shape ``(n, 2)`` [m], of a smooth random closed centre line.

    A polar curve ``r(phi) = size (1 + sum_k a_k cos(k phi + p_k) - D exp(-((phi - 1) /
    w)^2))`` with seeded random phases and a dent that brings two sections close to each
    other; ``noise`` adds Gaussian "survey" noise of that standard deviation [m] to every
    point.  ``SplinePath(sample_track(), closed=True)`` is a ~260 m track whose smallest
    radius is 3-5 m; examples, tests and benchmarks use it at other sizes.
    """
    rng = np.random.default_rng(seed)
    phi = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    r = np.ones(n)
    for k, a in zip(range(2, 6), (0.15, 0.08, 0.04, 0.02), strict=True):
        r += a * np.cos(k * phi + rng.uniform(0.0, 2 * np.pi))
    r -= 0.45 * np.exp(-(((phi - 1.0) / 0.45) ** 2))
    xy = np.column_stack([size * r * np.cos(phi), size * r * np.sin(phi)])
    return xy + rng.normal(0.0, noise, xy.shape) if noise else xy
