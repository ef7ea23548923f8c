"""Make ``track.csv``: a smooth random closed centre line (2,400 points, ~260 m, R >= 4 m).

A polar curve ``r(phi) = R0 (1 + sum_k a_k cos(k phi + p_k) - D exp(-((phi - 1) / w)^2))``
with random phases (seeded), a dent that brings two sections within ~15 m of each
other, and 1 cm of Gaussian "survey" noise on every point, written as ``x,y`` in
metres.  ``python examples/data/make_track.py`` rewrites it identically.
"""

from pathlib import Path

from runtime.sim.paths import sample_track

N, R0, NOISE = 2400, 40.0, 0.01


def track(seed: int = 7):
    return sample_track(N, R0, seed=seed, noise=NOISE)


if __name__ == "__main__":
    out = Path(__file__).with_name("track.csv")
    with open(out, "w", encoding="utf-8") as f:
        f.write("x,y\n")
        for x, y in track():
            f.write(f"{x:.4f},{y:.4f}\n")
    print(f"wrote {out}")
