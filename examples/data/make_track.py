"""Make ``track.csv``: a smooth random closed centre line (2,400 points, ~260 m, R >= 4 m).

A polar curve ``r(phi) = R0 (1 + sum_k a_k cos(k phi + p_k) - D exp(-((phi - 1) / w)^2))``
with random phases (seeded), a dent that brings two sections within ~15 m of each
other, and 1 cm of Gaussian "survey" noise on every point, written as ``x,y`` in
metres.  ``python examples/data/make_track.py`` rewrites it identically.
"""

from pathlib import Path

import numpy as np

N, R0, NOISE = 2400, 40.0, 0.01


def track(seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    phi = np.linspace(0.0, 2 * np.pi, N, endpoint=False)
    r = np.ones(N)
    for k, a in zip(range(2, 6), (0.15, 0.08, 0.04, 0.02), strict=True):
        r += a * np.cos(k * phi + rng.uniform(0.0, 2 * np.pi))
    r -= 0.45 * np.exp(-(((phi - 1.0) / 0.45) ** 2))
    xy = np.column_stack([R0 * r * np.cos(phi), R0 * r * np.sin(phi)])
    return xy + rng.normal(0.0, NOISE, xy.shape)


if __name__ == "__main__":
    out = Path(__file__).with_name("track.csv")
    with open(out, "w", encoding="utf-8") as f:
        f.write("x,y\n")
        for x, y in track():
            f.write(f"{x:.4f},{y:.4f}\n")
    print(f"wrote {out}")
