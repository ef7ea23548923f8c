"""Two decisions a user's centre line needs before it is tabulated, each said in words.

- **Open or closed** (:func:`decide_closed`): a closed circuit from a survey or a
  race-track file ends a spacing or so short of its start.  ``closed = None`` (TOML
  ``"auto"``) closes a path whose ends are within :data:`CLOSE_SPACINGS` point spacings
  and head the same way (within :data:`CLOSE_ANGLE`); the reason is kept.
- **How far the fit may leave the points** (:func:`deviation_limit`): the smoothing
  moves the line; by default it may move by half the track's half-width where the
  CSV gives the width, else by :data:`DEVIATION_FRACTION` of the tightest radius.  A
  fit beyond it is refused by :func:`check_deviation`, naming the place and the
  largest smoothing that keeps it.
"""

from __future__ import annotations

import math

import numpy as np

#: ``closed = "auto"``: the ends of a closed circuit are at most this many median point
#: spacings apart (a centre line usually stops one spacing short of its start).
CLOSE_SPACINGS = 3.0
#: ... and the last segment heads within this angle [rad] of the first (an open U-turn
#: whose ends come close heads back).
CLOSE_ANGLE = math.radians(45.0)
#: Without width columns the fit may leave the points by this fraction of the tightest
#: curvature radius of the fitted path.
DEVIATION_FRACTION = 0.05
#: With width columns it may leave them by this fraction of the half-width there.
HALF_WIDTH_FRACTION = 0.5


def decide_closed(pts: np.ndarray, closed: bool | None, size: float
                  ) -> tuple[bool, bool, str]:
    """``(closed, drop_last, why)`` for the points ``pts`` (after scale).

    ``drop_last``: the last point repeats the first (it is dropped from a closed path).
    """
    gap = math.hypot(*(pts[-1] - pts[0])) if len(pts) > 2 else math.inf
    repeated = gap <= 1e-9 * size
    steps = np.hypot(*np.diff(pts, axis=0).T)
    spacing = float(np.median(steps[steps > 1e-9 * size])) if np.any(steps > 1e-9 * size) \
        else 0.0
    if closed is not None:
        how = "closed" if closed else "open"
        return bool(closed), bool(closed and repeated), f"{how}: as given"
    if repeated:
        return True, True, "closed (auto): the last point repeats the first"
    if spacing <= 0.0:
        return False, False, "open (auto): no distinct points"
    ratio = gap / spacing

    def heading(a, b):
        return math.atan2(b[1] - a[1], b[0] - a[0])

    first, last = heading(pts[0], pts[1]), heading(pts[-2], pts[-1])
    turn = abs((last - first + math.pi) % (2 * math.pi) - math.pi)
    ends = f"the ends are {gap:.3g} m apart ({ratio:.2g} point spacings)"
    if ratio <= CLOSE_SPACINGS and turn <= CLOSE_ANGLE:
        return True, False, (f"closed (auto): {ends}, within {CLOSE_SPACINGS:g}, and the "
                             f"last segment heads {math.degrees(turn):.0f} deg from the first")
    if ratio <= CLOSE_SPACINGS:
        return False, False, (f"open (auto): {ends}, but the last segment heads "
                              f"{math.degrees(turn):.0f} deg from the first (more than "
                              f"{math.degrees(CLOSE_ANGLE):.0f}); set closed = true to close it")
    return False, False, (f"open (auto): {ends}, more than {CLOSE_SPACINGS:g}; set closed = "
                          "true to close it")


def fit_radius(fit) -> float:
    """The tightest curvature radius of a fitted curve (8 samples a knot interval)."""
    u = np.linspace(0.0, fit.U, 8 * max(1, round(fit.U / fit.knot_spacing)) + 1)
    d1, d2 = fit(u, 1), fit(u, 2)
    speed = np.hypot(d1[:, 0], d1[:, 1])
    k = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.maximum(speed, 1e-300) ** 3
    kmax = float(np.max(k))
    return 1.0 / kmax if kmax > 0 else math.inf


def deviation_limit(max_deviation, half_width: np.ndarray | None, fit
                    ) -> tuple[np.ndarray | None, str]:
    """The allowed deviation at each point [m] (None: no limit) and what it is."""
    n = len(fit.points)
    if max_deviation is None or max_deviation == "none":
        return None, "none (max_deviation = none)"
    if max_deviation != "auto":
        return np.full(n, float(max_deviation)), "as given"
    if half_width is not None:
        return (HALF_WIDTH_FRACTION * half_width,
                f"{HALF_WIDTH_FRACTION:g} x the track's half-width at each point (the CSV's "
                "width columns)")
    R = fit_radius(fit)
    return (np.full(n, DEVIATION_FRACTION * R),
            f"{DEVIATION_FRACTION:g} x the tightest radius {R:.3g} m")


def _worst(fit, limit: np.ndarray) -> tuple[int, float]:
    ratio = fit.residual / limit
    j = int(np.argmax(ratio))
    return j, float(ratio[j])


def _largest_smoothing(refit, smoothing: float, n: int = 16) -> float | None:
    """The largest smoothing below ``smoothing`` whose fit stays within its limit, or None.

    The limit may follow the fit (a fraction of its tightest radius, which tightens as
    the smoothing drops), so the feasible smoothings need not reach down to 0: a
    geometric scan from ``smoothing`` down to 1e-3 of it (and 0), then bisection between
    the largest feasible one and the one above it."""
    def ok(x):
        f, lim = refit(x)
        return _worst(f, lim)[1] <= 1.0

    grid = [smoothing * 10 ** (-3 * k / n) for k in range(1, n + 1)] + [0.0]
    above = smoothing
    for x in grid:
        if ok(x):
            lo, hi = x, above
            for _ in range(10):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if ok(mid) else (lo, mid)
            return lo
        above = x
    return None


def check_deviation(fit, limit, why: str, refit, smoothing: float, scale: float) -> None:
    """Refuse a fit that leaves a point by more than ``limit`` (``refit(smoothing)``
    rebuilds the fit and its limit at another smoothing, for the suggestion)."""
    if limit is None:
        return
    j, ratio = _worst(fit, limit)
    if ratio <= 1.0:
        return
    keep = _largest_smoothing(refit, smoothing)
    x, y = fit.points[j]
    where = (f"at point {j + 1} of {len(fit.points)} (x, y = {x / scale:.6g}, {y / scale:.6g} "
             f"in the file's units)")
    fix = (f"smoothing <= {keep:.3g} m keeps it" if keep is not None else
           "no smoothing keeps it (less smoothing also tightens the bends, and the limit "
           "with them: check scale and the points' noise)")
    raise ValueError(f"the fitted line leaves the points by {fit.residual[j]:.3g} m {where}, "
                     f"more than max_deviation = {limit[j]:.3g} m there ({why}) with "
                     f"smoothing = {smoothing:g} m: {fix}, or set max_deviation")
