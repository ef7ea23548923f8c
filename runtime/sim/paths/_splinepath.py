"""A user's path from x, y points (a CSV centre line): :class:`SplinePath` and its CSV reader."""

from __future__ import annotations

import math
import warnings
from pathlib import Path as FilePath

import numpy as np

from runtime.sim.paths._common import _GL_W, _GL_X
from runtime.sim.paths._csv import read_track_csv
from runtime.sim.paths._fitcheck import check_deviation, decide_closed, deviation_limit
from runtime.sim.paths._jet import _jet_deriv, _jet_div, _jet_mul, _jet_sqrt
from runtime.sim.paths._smoothing import SmoothingFit
from runtime.sim.paths._table import TABLE_SPACING, TabulatedPath

#: Default smoothing length [m] (see :mod:`runtime.sim.paths._smoothing`).
DEFAULT_SMOOTHING = 1.0
#: Above this ``max|curv'''| R^4`` the path is called rough (a warning): the noise of the
#: points, not the track, then drives the robust gain (on the shipped track: 439 at
#: smoothing 0.5 m, 17 at 1 m, ~1e9 interpolating its 1 cm noise).
ROUGH_CURV3 = 100.0
#: Newton steps of u(s) after the cubic Hermite start (its error is ~1e-9 of a knot
#: interval; one step takes it to rounding).
NEWTON_STEPS = 1
#: Default smallest curvature radius the robot is asked to follow [m].
DEFAULT_MIN_RADIUS = 1.0


class SplinePath(TabulatedPath):
    """Path through (near) x, y points: a smoothing quintic spline, tabulated by arc length.

    Parameters
    ----------
    points : array_like (n, 2)
        The centre line [m before ``scale``], at least 6 points.
    closed : bool or None
        A closed loop (laps).  ``None`` (auto): closed if the last point repeats the
        first (it is dropped) or the ends are within a few point spacings and head the
        same way (:func:`~runtime.sim.paths._fitcheck.decide_closed`); :meth:`describe`
        says which and why (``closed_why``).
    scale : float
        Factor on the coordinates and widths (a track drawn in other units or sizes).
        Every length below is in metres *after* scaling.
    smoothing : float
        Smoothing length ``L_s`` [m, after scale], >= 0: wiggles much shorter than
        ``2 pi L_s`` are removed (``curv'''`` stays bounded), bends much longer kept.
        0 fits the knots by least squares (interpolates when ``spacing`` is the point
        spacing).
    spacing : float, optional
        Resampling: knot spacing of the spline [m, after scale] (default the median
        point spacing).  Fewer knots smooth too.
    min_radius : float
        Smallest curvature radius the path may have [m]; a tighter bend is a
        ``ValueError`` saying where (increase ``smoothing`` or check ``scale``).
    table_spacing : float, optional
        Arc-length spacing of the geometry table [m]; default a quarter of the knot
        spacing within [2 cm, 25 cm] (the Taylor series from the nearest node is exact
        to ~1e-12 m over half of it on a path whose radius is metres).
    max_deviation : float, "auto" or None
        How far the fitted line may leave any point [m, after scale].  ``"auto"``
        (default): half the track's half-width where ``half_width`` is given (a CSV
        with width columns), else 5 % of the fitted path's tightest radius; None: no
        limit.  A fit beyond it is a ``ValueError`` naming the point and the largest
        smoothing that stays within it.
    half_width : array_like (n,), optional
        The track's half-width at each point [m, before scale], as the CSV gives it.

    Notes
    -----
    :meth:`describe` reports the length, the smallest radius and where it is, the
    bounds of ``curv', curv'', curv'''`` and the deviation from the points.
    """

    def __init__(self, points, *, closed: bool | None = None, scale: float = 1.0,
                 smoothing: float = DEFAULT_SMOOTHING, spacing: float | None = None,
                 min_radius: float = DEFAULT_MIN_RADIUS, table_spacing: float | None = None,
                 max_deviation: float | str | None = "auto", half_width=None):
        for name, value, lo in (("scale", scale, 0.0), ("smoothing", smoothing, None),
                                ("min_radius", min_radius, None),
                                ("table_spacing", 1.0 if table_spacing is None
                                 else table_spacing, 0.0)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or (value <= lo if lo is not None else value < 0):
                rel = "> 0" if lo is not None else ">= 0"
                raise ValueError(f"{name}={value!r}: must be a finite number {rel}")
        try:
            pts = np.array(points, dtype=float) * float(scale)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"points: not an (n, 2) array of numbers ({exc})") from None
        if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
            raise ValueError(f"points: shape {pts.shape}, expected finite (n, 2)")
        if max_deviation not in ("auto", None, "none") and (
                isinstance(max_deviation, bool) or not isinstance(max_deviation, (int, float))
                or not math.isfinite(max_deviation) or max_deviation <= 0):
            raise ValueError(f"max_deviation={max_deviation!r}: must be a finite number > 0 "
                             "[m], 'auto' or None (no limit)")
        if half_width is not None:
            half_width = np.asarray(half_width, dtype=float) * float(scale)
            if half_width.shape != (len(pts),):
                raise ValueError(f"half_width: {half_width.shape}, expected one per point "
                                 f"({len(pts)})")
        size = max(1.0, float(np.max(np.abs(pts)))) if pts.size else 1.0
        closed, drop_last, closed_why = decide_closed(pts, closed, size)
        if drop_last:
            pts = pts[:-1]
            half_width = None if half_width is None else half_width[:-1]
        steps = np.hypot(*np.diff(pts, axis=0).T)
        keep = np.concatenate([[True], steps > 1e-9 * size])  # repeated points add nothing
        pts = pts[keep]
        half_width = None if half_width is None else half_width[keep]
        if len(pts) < 6:
            raise ValueError(f"points: {len(pts)} distinct points, at least 6 are needed")
        steps = np.hypot(*np.diff(np.vstack([pts, pts[:1]]) if closed else pts, axis=0).T)
        if spacing is None:
            spacing = float(np.median(steps))
        elif isinstance(spacing, bool) or not isinstance(spacing, (int, float)) \
                or not (math.isfinite(spacing) and spacing > 0):
            raise ValueError(f"spacing={spacing!r}: must be a finite number > 0")
        def refit(smooth: float):
            f = SmoothingFit(pts, closed=bool(closed), knot_spacing=float(spacing),
                             smoothing=float(smooth))
            return f, deviation_limit(max_deviation, half_width, f)[0]

        fit = SmoothingFit(pts, closed=bool(closed), knot_spacing=float(spacing),
                           smoothing=float(smoothing))
        limit, limit_why = deviation_limit(max_deviation, half_width, fit)
        check_deviation(fit, limit, limit_why, refit, float(smoothing), float(scale))
        if table_spacing is None:
            table_spacing = min(max(fit.knot_spacing / 4, TABLE_SPACING), 0.25)
        s_nodes, xy, phi, jets = _arc_length_table(fit, table_spacing)
        jets = _septic_curvature(s_nodes, jets, bool(closed))
        super().__init__(s_nodes[1] - s_nodes[0], xy, phi, jets, closed=bool(closed))
        self._fit = fit
        self._options = dict(closed=bool(closed), scale=float(scale), smoothing=float(smoothing),
                             spacing=float(fit.knot_spacing), min_radius=float(min_radius),
                             max_deviation=max_deviation)
        self._n_points = len(pts)
        self._closed_why = closed_why
        self._limit = None if limit is None else float(np.min(limit))
        self._limit_why = limit_why
        self._csv: dict = {}
        if self.R < min_radius:
            k = np.abs(self._nodes[:, 6])
            j = int(np.argmax(k))
            raise ValueError(
                f"the path's curvature radius drops to {1 / k[j]:.3g} m at s = "
                f"{self._nodes[j, 0]:.4g} m (x, y = {self._nodes[j, 1]:.4g}, "
                f"{self._nodes[j, 2]:.4g}), below min_radius = {min_radius:g} m: increase "
                "smoothing, check the points (scale?) or lower min_radius")

        k3 = float(np.max(np.abs(self._nodes[:, 9])))
        if math.isfinite(self.R) and k3 * self.R**4 > ROUGH_CURV3:
            warnings.warn(
                f"SplinePath: max |curv'''| = {k3:.3g} 1/m^4 is large for a path of radius "
                f"{self.R:.3g} m (|curv'''| R^4 = {k3 * self.R**4:.3g} > {ROUGH_CURV3:g}): the "
                "robust gain chi and the steering torque grow with it; increase smoothing "
                f"(now {smoothing:g} m) or spacing", RuntimeWarning, stacklevel=2)

    @classmethod
    def from_csv(cls, file: str | FilePath, **options) -> SplinePath:
        """:func:`~runtime.sim.paths._csv.read_track_csv` (the format: docs/tracks.md),
        then the constructor's ``options``; width columns give ``half_width``."""
        track = read_track_csv(file)
        path = cls(track.points, half_width=track.half_width, **options)
        path._csv = {"file": str(file), **track.describe()}
        return path

    @property
    def source_points(self) -> np.ndarray:
        """The points the line was fitted to [m, after scale] (drawn beside it)."""
        return self._fit.points

    @property
    def options(self) -> dict:
        return dict(self._options)

    def describe(self) -> dict:
        """Length, smallest radius and where, bounds of the curvature's derivatives [1/m^k],
        deviation from the points [m], table size."""
        k = self._nodes[:, 6:10]
        j = int(np.argmax(np.abs(k[:, 0])))
        worst = int(np.argmax(self._fit.residual))
        return {"kind": "spline", "points": self._n_points, **self._options,
                "closed_why": self._closed_why,
                "length": self.length, "R": self.R, "R_at_s": float(self._nodes[j, 0]),
                "R_at_xy": [float(self._nodes[j, 1]), float(self._nodes[j, 2])],
                "max_abs_curv": [float(v) for v in np.max(np.abs(k), axis=0)],
                "fit_deviation_max": self._fit.max_deviation,
                "fit_deviation_rms": self._fit.rms_deviation,
                "fit_deviation_at_xy": [float(v) for v in self._fit.points[worst]],
                "deviation_limit": self._limit, "deviation_limit_why": self._limit_why,
                **({"csv": self._csv} if self._csv else {}),
                "table_spacing": self.spacing, "table_bytes": self.nbytes}

    def __repr__(self) -> str:
        return (f"SplinePath({self._n_points} points, length {self.length:.6g} m, "
                f"closed={self.closed}, R = {self.R:.4g} m)")


def _septic_curvature(s: np.ndarray, k: np.ndarray, closed: bool) -> np.ndarray:
    """The node jets of the septic spline in ``s`` that interpolates ``curv`` at the nodes.

    A quintic spline's ``curv'''`` (it needs ``r^(5)``) jumps at every knot, and the
    table's degree-7 Hermite polynomials (C^3 across nodes) bridge each jump within one
    table interval: the closed loop's right-hand side then changes steeply there, and
    CVODES paid for it (on ``examples/data/track.csv`` ~420,000 steps and 53,000
    error-test failures per km, against ~240,000 steps on an analytic path of the same
    radius; the count does not depend on the table spacing, so the knots, not the
    table's joins, are the cause).  The septic interpolant (knots at the nodes, periodic
    on a closed path, the exact end jets on an open one) is C^6, and each of its pieces
    is a degree-7 polynomial, so the table reproduces it exactly: the table's curvature
    becomes C^6 across every node.  It leaves ``curv`` at the nodes as it is and moves
    ``curv'`` by ~1e-7, ``curv''`` by ~1e-5 and ``curv'''`` by ~3e-3 1/m^k next to the
    knots (the jumps it smooths), none of the lap's figures at the digits
    docs/simulation.md prints; CVODES' steps per km drop by a fifth, its error-test
    failures by three fifths (``make bench`` -> ``sim_lap_csv_steps_per_km``).
    """
    from scipy.interpolate import make_interp_spline

    if closed:
        spline = make_interp_spline(s, k[:, 0], k=7, bc_type="periodic")
    else:
        ends = ([(m, k[0, m]) for m in (1, 2, 3)], [(m, k[-1, m]) for m in (1, 2, 3)])
        spline = make_interp_spline(s, k[:, 0], k=7, bc_type=ends)
    out = np.column_stack([k[:, 0]] + [spline(s, m) for m in (1, 2, 3)])
    if closed:
        out[-1] = out[0]
    return out


def _arc_length_table(fit: SmoothingFit, spacing: float):
    """Nodes at uniform arc length: s, Q, unwrapped heading, (curv..curv''') in s."""
    # Arc length at a grid of u (2 sub-intervals per knot interval, 16-point Gauss: the
    # speed is smooth on them, the quadrature exact to rounding).
    m = 2 * max(1, round(fit.U / fit.knot_spacing))
    ug = np.linspace(0.0, fit.U, m + 1)
    a, b = ug[:-1], ug[1:]
    gl = a[:, None] + (b - a)[:, None] * _GL_X
    speed = np.hypot(*np.moveaxis(fit(gl, 1), -1, 0))
    sg = np.concatenate([[0.0], np.cumsum((b - a) * (speed @ _GL_W))])
    L = float(sg[-1])
    n = max(2, math.ceil(L / spacing))
    s = np.linspace(0.0, L, n + 1)
    # u(s): cubic Hermite on the grid (du/ds = 1/|r'|), then Newton on the quadrature.
    i = np.clip(np.searchsorted(sg, s, side="right") - 1, 0, m - 1)
    sp0 = np.hypot(*fit(ug[i], 1).T)
    sp1 = np.hypot(*fit(ug[i + 1], 1).T)
    ds = sg[i + 1] - sg[i]
    t = (s - sg[i]) / ds
    du = ug[i + 1] - ug[i]
    u = (ug[i] * (1 + 2 * t) * (1 - t) ** 2 + ds / sp0 * t * (1 - t) ** 2
         + ug[i + 1] * t * t * (3 - 2 * t) - ds / sp1 * t * t * (1 - t))
    for _ in range(NEWTON_STEPS):
        q = ug[i][:, None] + (u - ug[i])[:, None] * _GL_X
        part = (u - ug[i]) * (np.hypot(*np.moveaxis(fit(q, 1), -1, 0)) @ _GL_W)
        u = np.clip(u - (sg[i] + part - s) / np.hypot(*fit(u, 1).T), ug[i], ug[i] + du)
    if fit.closed:
        u[-1] = fit.U  # the last node is the first one again
    r = [fit(u, nu) for nu in range(6)]
    xy = r[0] if not fit.closed else np.vstack([r[0][:-1], r[0][:1]])
    taylor = np.array([r[nu] / math.factorial(nu) for nu in range(6)])  # (6, N, 2)
    x1, y1 = _jet_deriv(taylor[..., 0]), _jet_deriv(taylor[..., 1])
    x2, y2 = _jet_deriv(x1), _jet_deriv(y1)
    speed = _jet_sqrt(_jet_mul(x1, x1) + _jet_mul(y1, y1))
    curv = _jet_div(_jet_mul(x1, y2) - _jet_mul(y1, x2), _jet_mul(_jet_mul(speed, speed), speed))
    jets = [curv]
    for _ in range(3):
        jets.append(_jet_div(_jet_deriv(jets[-1]), speed))
    k = np.column_stack([j[0] for j in jets])
    phi = np.unwrap(np.arctan2(r[1][:, 1], r[1][:, 0]))
    if fit.closed:
        k[-1] = k[0]
    return s, xy, phi, k
