"""Fast scalar path geometry for the simulation loops.

:meth:`runtime.sim.paths.Path.project` and :meth:`~runtime.sim.paths.Path.curvature`
are exact but go through numpy, ~30-300 us per scalar call; a closed loop calls
them at every RK4 stage.  :func:`fast_geometry` gives the same quantities with
plain Python floats:

* :class:`~runtime.sim.paths.Circle`, :class:`~runtime.sim.paths.StraightLine`: closed
  form (exact; ~0.5 us).
* a :class:`~runtime.sim.paths.TabulatedPath` (a CSV/spline path): its own table;
  any other finite path of a user: tabulated once as a ``TabulatedPath`` (2 cm nodes,
  10 MB per km);
* the waypoint and sinusoidal paths: a :class:`JetTable`, filled lazily chunk by chunk with one
  vectorized call of the exact geometry per chunk, evaluated by Taylor series
  about the nearest node (spacing ``h = 1 mm``, so ``|delta| <= 0.5 mm``).  The
  position is expanded to fifth order with the Frenet-Serret formulas
  (``Q' = T``, ``T' = curv N``, ``N' = -curv T``) and the heading to fourth: both
  exact to rounding (the first neglected terms are ``delta^6 / 720`` and
  ``delta^5 / 120``).  ``curv, curv', curv''`` carry truncation errors of
  ``delta^4 / 24``, ``delta^3 / 6``, ``delta^2 / 2`` times ``curv''''`` and
  ``curv'''`` one of ``|delta| curv''''`` (<= 5e-4 curv''''; it also smooths the
  jumps of ``curv'''`` at the knots of a waypoint spline over half a node).
  The curvature of :class:`~runtime.sim.paths.SinusoidalCurvature` is evaluated in
  closed form instead (exact).

The projection is Newton's method on the tangent condition, warm-started at the
previous ``s`` (as :meth:`Path.project` with ``s_guess``); without a guess, or
if Newton fails, it falls back to the exact :meth:`Path.project`.
``tests/test_sim_geometry.py`` checks every fast path against the exact one.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from runtime.sim import paths
from runtime.sim.paths._jet import frenet_coefficients

_TWO_PI = 2.0 * math.pi
#: Node spacing [m] of the jet tables and nodes per lazily filled chunk.
SPACING = 1e-3
CHUNK = 4096


class NonFinitePose(ValueError):
    """The pose to project is not finite (the integration blew up)."""


def _outside(x: float, y: float, distance: float, R: float) -> Exception:
    if not math.isfinite(distance):
        return NonFinitePose(f"non-finite pose ({x!r}, {y!r})")
    return paths.PathProjectionError(
        f"pose ({x:.6g}, {y:.6g}) is {distance:.6g} m from the path, not closer than "
        f"R = {R:.6g} m = 1/max|curv|: path coordinates undefined", distance=distance, R=R)


class FastGeometry:
    """``project(x, y, psi, s_guess) -> (s, d, theta)`` and ``curvature(s) -> (curv,
    curv', curv'', curv''')`` as plain callables; ``constant`` is the curvature
    4-tuple when it does not depend on ``s`` (circle, line), else None."""

    __slots__ = ("project", "curvature", "constant", "kind")

    def __init__(self, project: Callable, curvature: Callable,
                 constant: tuple[float, float, float, float] | None, kind: str):
        self.project, self.curvature, self.constant, self.kind = (project, curvature,
                                                                   constant, kind)


def fast_geometry(path: paths.Path) -> FastGeometry:
    """The fastest exact-to-rounding scalar geometry for ``path`` (see the module doc)."""
    if isinstance(path, paths.Circle):
        return _circle(path)
    if isinstance(path, paths.StraightLine):
        return _line(path)
    if isinstance(path, paths.TabulatedPath):
        return FastGeometry(path.fast_project, path.fast_curvature, None, "tabulated path")
    if (math.isfinite(path.length) and not isinstance(path, (paths.WaypointPath,
                                                             paths.SinusoidalCurvature))):
        # A user's own finite path: tabulated once (vectorized calls of its geometry).
        table = paths.TabulatedPath.from_path(path)
        return FastGeometry(table.fast_project, table.fast_curvature, None, "tabulated path")
    table = JetTable(path)
    curvature = table.curvature
    if isinstance(path, paths.SinusoidalCurvature):
        a, w = path.amplitude, 2 * math.pi / path.wavelength
        sin, cos = math.sin, math.cos

        def curvature(s):  # noqa: F811 (closed form replaces the table's)
            ws = w * s
            sn, cs = sin(ws), cos(ws)
            return a * sn, a * w * cs, -a * w * w * sn, -a * w * w * w * cs

    return FastGeometry(table.project, curvature, None, "jet table")


def _circle(path: paths.Circle) -> FastGeometry:
    cx, cy = path.center
    R, L = path.radius, path.length
    sign = 1.0 if path.ccw else -1.0
    half_pi = math.pi / 2
    atan2, hypot, remainder = math.atan2, math.hypot, math.remainder
    const = (sign / R, 0.0, 0.0, 0.0)

    def project(x, y, psi, s_guess=None):
        ex, ey = x - cx, y - cy
        r = hypot(ex, ey)
        d = sign * (R - r)
        if not abs(d) < R:
            raise _outside(x, y, abs(d), R)
        s = (sign * atan2(ey, ex) * R) % L
        if s_guess is not None:
            s += L * round((s_guess - s) / L)
        return s, d, remainder(psi - sign * (s / R + half_pi), _TWO_PI)

    return FastGeometry(project, lambda s: const, const, "circle")


def _line(path: paths.StraightLine) -> FastGeometry:
    ox, oy = path.origin
    ang, R = path.angle, path.R
    c, sn = math.cos(ang), math.sin(ang)
    remainder = math.remainder
    const = (0.0, 0.0, 0.0, 0.0)

    def project(x, y, psi, s_guess=None):
        ex, ey = x - ox, y - oy
        d = -ex * sn + ey * c
        if not abs(d) < R:
            raise _outside(x, y, abs(d), R)
        return ex * c + ey * sn, d, remainder(psi - ang, _TWO_PI)

    return FastGeometry(project, lambda s: const, const, "line")


class JetTable:
    """Lazily tabulated Frenet jets of a path, evaluated by Taylor series.

    Node ``i`` at ``s_i = i h`` holds ``(s_i, Qx, Qy, Tx, Ty, heading, curv, curv',
    curv'', curv''')`` and the Taylor coefficients of the position along ``T`` and
    ``N``.  Chunks of :data:`CHUNK` nodes are computed on first use by one
    vectorized call of the exact geometry.  Nodes beyond the ends of an open
    path do not exist: asking for them raises :class:`PathProjectionError`.
    """

    def __init__(self, path: paths.Path, spacing: float = SPACING, chunk: int = CHUNK):
        self.path, self.h, self.n = path, float(spacing), int(chunk)
        self._chunks: dict[int, np.ndarray] = {}
        self._last_i, self._last_row = None, None
        L = path.length
        self._period = L if path.closed else None
        self._lo, self._hi = (0.0, L) if (math.isfinite(L) and not path.closed) else (
            -math.inf, math.inf)
        self.R = path.R

    def _fill(self, c: int) -> np.ndarray:
        i = np.arange(c * self.n, (c + 1) * self.n)
        s = i * self.h
        if self._period is not None:
            s_eval = np.mod(s, self._period)
        else:
            s_eval = s
        inside = (s_eval >= self._lo - 1e-12) & (s_eval <= self._hi + 1e-12)
        if inside.any():
            se = np.clip(s_eval[inside], self._lo, self._hi)
            qx, qy = (np.asarray(a, dtype=float) for a in self.path.position(se))
            phi = np.asarray(self.path.heading(se), dtype=float)
            k = np.column_stack([np.asarray(a, dtype=float) for a in self.path.curvature(se)])
            # The TabulatedPath's node layout: s, Q, T, heading, the jets, a3..a5, b2..b5.
            table = np.column_stack([s[inside], qx, qy, np.cos(phi), np.sin(phi), phi, k,
                                     frenet_coefficients(k)])
            rows = np.full((self.n, 17), np.nan)
            rows[inside] = table
        else:
            rows = np.full((self.n, 1), np.nan)
        # 17 doubles per node (a numpy block per chunk: 136 B a node, not a tuple of floats).
        self._chunks[c] = rows
        return rows

    def node(self, s: float) -> tuple:
        """The node nearest to ``s`` (raises PathProjectionError beyond an end)."""
        i = round(s / self.h)
        if i == self._last_i:
            return self._last_row
        c, j = divmod(i, self.n)
        rows = self._chunks.get(c)
        if rows is None:
            rows = self._fill(c)
        row = rows[j]
        if row[0] != row[0]:  # NaN: no node there
            raise paths.PathProjectionError(
                f"s = {s:.6g} m is beyond the ends [0, {self._hi:.6g}] of the path")
        row = tuple(row.tolist())
        self._last_i, self._last_row = i, row
        return row

    def frame(self, s: float) -> tuple[float, float, float, float, float, float]:
        """``(Qx, Qy, Tx, Ty, heading, curv)`` at ``s``."""
        (si, qx, qy, tx, ty, phi, k0, k1, k2, k3,
         aT3, aT4, aT5, bN2, bN3, bN4, bN5) = self.node(s)
        e = s - si
        e2 = e * e
        a = e + e2 * e * (aT3 + e * (aT4 + e * aT5))
        b = e2 * (bN2 + e * (bN3 + e * (bN4 + e * bN5)))
        ph = phi + e * (k0 + e * (k1 / 2 + e * (k2 / 6 + e * k3 / 24)))
        return (qx + a * tx - b * ty, qy + a * ty + b * tx, math.cos(ph), math.sin(ph), ph,
                k0 + e * (k1 + e * (k2 / 2 + e * k3 / 6)))

    def curvature(self, s: float) -> tuple[float, float, float, float]:
        """``(curv, curv', curv'', curv''')`` at ``s`` by Taylor from the nearest node."""
        row = self.node(s)
        e = s - row[0]
        k0, k1, k2, k3 = row[6], row[7], row[8], row[9]
        return (k0 + e * (k1 + e * (k2 / 2 + e * k3 / 6)), k1 + e * (k2 + e * k3 / 2),
                k2 + e * k3, k3)

    def project(self, x: float, y: float, psi: float, s_guess: float | None = None
                ) -> tuple[float, float, float]:
        """``(s, d, theta)`` by Newton from ``s_guess`` (exact :meth:`Path.project`
        without a guess or if Newton does not converge)."""
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(psi)):
            raise NonFinitePose(f"non-finite pose ({x!r}, {y!r}, {psi!r})")
        if s_guess is None:
            return self._exact(x, y, psi, None)
        s = s_guess
        tol = paths.PROJECTION_TOL * max(1.0, math.hypot(x, y))
        frame = self.frame
        for _ in range(20):
            qx, qy, tx, ty, ph, k = frame(s)
            ex, ey = x - qx, y - qy
            g = ex * tx + ey * ty
            d = -ex * ty + ey * tx
            if abs(g) <= tol:
                if not abs(d) < self.R:
                    raise _outside(x, y, math.hypot(ex, ey), self.R)
                if not self._lo <= s <= self._hi:
                    raise paths.PathProjectionError(
                        f"pose ({x:.6g}, {y:.6g}): closest point s = {s:.6g} m is beyond the "
                        f"ends [0, {self._hi:.6g}] of the path")
                return s, d, math.remainder(psi - ph, _TWO_PI)
            slope = 1.0 - k * d
            s += g / slope if slope > 0.2 else g
        return self._exact(x, y, psi, s_guess)

    def _exact(self, x, y, psi, s_guess):
        s, d, theta = self.path.project(x, y, psi, s_guess)
        return float(s), float(d), float(theta)
