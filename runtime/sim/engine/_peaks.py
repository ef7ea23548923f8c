"""Torque extrema of the continuous solution, refined below the output grid.

The output grid (default 1 ms) samples the torques; their extrema fall between
samples (Section V: max |tau1| 73.73 N m on the 1 ms grid, 73.98 N m at
t = 9.41 ms).  For each of the largest local extrema on the grid, the solution is
re-integrated from the sample before it over the two intervals around it with
:data:`SUB` outputs, the extremum located there, and the window shrunk around it
(by SUB/2 per level) until it is narrower than :data:`MIN_WIDTH` or the value
stops changing (relative :data:`REL_TOL`).  The torque is smooth between the
solver's steps, so this converges; the convergence in the tolerances is what
``tests/test_engine.py`` checks.
"""

from __future__ import annotations

import numpy as np

from runtime.sim.engine._solver import Integrators

SUB = 64  #: outputs per refinement window
LEVELS = 6  #: at most this many refinements per candidate
MIN_WIDTH = 1e-9  #: [s] stop below this window width
REL_TOL = 1e-11  #: stop when a level changes the extremum by less (relative)
CANDIDATES = 3  #: local extrema of the grid refined per channel and sign


def _local_maxima(a: np.ndarray, k: int) -> list[int]:
    """Indices of the ``k`` largest local maxima of ``a`` (ends included)."""
    n = len(a)
    if n == 0:
        return []
    if n == 1:
        return [0]
    left = np.r_[True, a[1:] > a[:-1]]
    right = np.r_[a[:-1] >= a[1:], True]
    idx = np.flatnonzero(left & right)
    return [int(i) for i in idx[np.argsort(-a[idx], kind="stable")][:k]]


def refine_extrema(ints: Integrators, t: np.ndarray, X: np.ndarray, tau: np.ndarray
                   ) -> dict[str, dict[str, float]]:
    """Extrema of each torque channel (``tau1``, ``tau2``): min and max, their times,
    the grid values, and how many refinement windows were integrated.

    Parameters
    ----------
    t : (n,) sample times; X : (n_state, n) states; tau : (n, 2) torques at the samples.
    """
    out: dict[str, dict[str, float]] = {}
    n = len(t)
    windows = 0
    for ch in range(2):
        rec: dict[str, float] = {}
        for sign, key in ((1.0, "max"), (-1.0, "min")):
            a = sign * tau[:, ch]
            best = float(a.max()) if n else np.nan
            t_best = float(t[int(a.argmax())]) if n else np.nan
            rec[f"grid_{key}"] = sign * best
            for k in _local_maxima(a, CANDIDATES):
                lo, hi = max(k - 1, 0), min(k + 1, n - 1)
                # Between its neighbours a smooth extremum exceeds the sample by less
                # than the larger step to a neighbour: skip a candidate that cannot win.
                reach = max(abs(a[k] - a[lo]), abs(a[k] - a[hi]))
                if hi == lo or a[k] + reach < best:
                    continue
                x0, t0, width = X[:, lo], float(t[lo]), float(t[hi] - t[lo])
                value = float(a[k])
                for _ in range(LEVELS):
                    H = width / SUB
                    Xs, _, fail = ints.advance(x0, t0, H, SUB)
                    windows += 1
                    if fail is not None or Xs.shape[1] < SUB:
                        break
                    ts = t0 + H * np.arange(SUB + 1)
                    xs = np.hstack([x0[:, None], Xs])
                    vals = sign * ints.torques(ts, xs)[:, ch]
                    j = int(np.argmax(vals))
                    new = float(vals[j])
                    if new > best:
                        best, t_best = new, float(ts[j])
                    done = abs(new - value) <= REL_TOL * max(abs(new), 1.0)
                    value = new
                    j0 = max(j - 1, 0)
                    x0, t0, width = xs[:, j0], float(ts[j0]), float(ts[min(j + 1, SUB)] - ts[j0])
                    if done or width < MIN_WIDTH:
                        break
            rec[key] = sign * best
            rec[f"t_{key}"] = t_best
        out[f"tau{ch + 1}"] = rec
    out["windows"] = windows
    return out
