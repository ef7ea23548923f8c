"""The path's terms of the engine's closed loop in CasADi: the curvature jet and the projection.

How a path enters (:class:`PathForm`, part of the model's structure) and the numbers it
contributes to the parameter vector (:func:`path_values`): a path-frame curvature in
closed form (circle, line, sinusoid: one formula), a table path's interval polynomial
(:func:`polynomial_jet` of the row the C driver or :func:`table_row` looks up), or the
exact projection of a world-frame pose on a circle or a line (:func:`project`).
"""

from __future__ import annotations

import enum
import math

import casadi as ca
import numpy as np

from runtime.sim import paths


class Unsupported(ValueError):
    """The scenario's closed loop has no closed form here (the reason is the message)."""



#: Columns of a table path's interval polynomial (c_0..c_7, TabulatedPath.curvature_table).
TABLE_COLUMNS = 8


class PathForm(enum.Enum):
    """How the path enters the closed loop (part of the :class:`Structure`)."""

    ANALYTIC = "analytic"        # path frame, curv(s) = k0 + a sin(w s) (circle, line, sinusoid)
    TABLE = "table"              # path frame, a table's interval polynomials
    WORLD_CIRCLE = "world_circle"  # world frame, the circle's projection in closed form
    WORLD_LINE = "world_line"    # world frame, the line's projection


PATH_SIZE = {PathForm.ANALYTIC: 3, PathForm.TABLE: 0, PathForm.WORLD_CIRCLE: 5,
              PathForm.WORLD_LINE: 5}



def path_values(form: PathForm, path: paths.Path) -> list[float]:
    """The ``path`` segment: ``(k0, a, w)`` of ``curv = k0 + a sin(w s)`` (path frame), the
    circle's ``(k0, cx, cy, R, sign)`` or the line's ``(ox, oy, cos, sin, angle)`` (world
    frame)."""
    if form is PathForm.TABLE:
        return []
    if isinstance(path, paths.Circle):
        sign = 1.0 if path.ccw else -1.0
        if form is PathForm.WORLD_CIRCLE:
            return [sign / path.radius, *path.center, path.radius, sign]
        return [sign / path.radius, 0.0, 0.0]
    if isinstance(path, paths.StraightLine):
        if form is PathForm.WORLD_LINE:
            return [*path.origin, math.cos(path.angle), math.sin(path.angle), path.angle]
        return [0.0, 0.0, 0.0]
    if isinstance(path, paths.SinusoidalCurvature):
        return [0.0, path.amplitude, 2 * math.pi / path.wavelength]
    raise Unsupported(f"{type(path).__name__}: no closed-form curvature")


def polynomial_jet(row: ca.SX, u: ca.SX) -> ca.SX:
    """``(curv, curv', curv'', curv''')`` of ``sum_m c_m u^m`` (Horner in ``u``)."""
    jet = []
    for k in range(4):
        acc = ca.SX(0)
        for m in range(TABLE_COLUMNS - 1, k - 1, -1):
            acc = acc * u + math.perm(m, k) * row[m]
        jet.append(acc)
    return ca.vertcat(*jet)


def analytic_jet(seg: ca.SX, s: ca.SX) -> ca.SX:
    """``(curv, curv', curv'', curv''')`` of ``curv = k0 + a sin(w s)``: the circle (``a = 0``),
    the line (all zero) and the sinusoidal path (``k0 = 0``) exactly."""
    k0, a, w = seg[0], seg[1], seg[2]
    sn, cs = ca.sin(w * s), ca.cos(w * s)
    return ca.vertcat(k0 + a * sn, a * w * cs, -a * w**2 * sn, -a * w**3 * cs)


def project(form: PathForm, seg: ca.SX, x: ca.SX, y: ca.SX, psi: ca.SX):
    """Exact path coordinates ``(s, d, theta)`` and the curvature jet of the pose (circle,
    line) in closed form.

    ``s`` of the circle is the polar angle times the radius, in (-pi R, pi R]: correct
    up to whole laps (unwrapped when recorded); the dynamics do not depend on it.
    """
    if form is PathForm.WORLD_CIRCLE:
        k0, cx, cy, radius, sign = (seg[i] for i in range(5))
        rx, ry = x - cx, y - cy
        angle = ca.atan2(ry, rx)
        rho = ca.sqrt(rx * rx + ry * ry)
        s = sign * angle * radius
        d = sign * (radius - rho)
        heading = angle + sign * math.pi / 2
        jet = ca.vertcat(k0, 0, 0, 0)
    else:
        ox, oy, c, sn, heading = (seg[i] for i in range(5))
        s = (x - ox) * c + (y - oy) * sn
        d = -(x - ox) * sn + (y - oy) * c
        jet = ca.SX.zeros(4)
    dpsi = psi - heading
    return s, d, ca.atan2(ca.sin(dpsi), ca.cos(dpsi)), jet


def table_row(path: paths.TabulatedPath, s: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The row of a table path's interval that holds ``s`` (modulo the length on a closed
    path) and its abscissa ``sref`` (so that ``u = s - sref``), in the SX graph: what the
    compiled driver's C lookup computes.

    The row is looked up by a linear interpolant evaluated at the interval's index
    (exactly a grid point, so the row itself; O(log n) per evaluation, one call node in
    the SX graph); ``floor`` has a zero derivative, so the Jacobian is the polynomial's.
    Beyond the ends of an open path the end intervals' polynomials extrapolate (the run
    stops at the end: ``runtime.sim.engine._run``).
    """
    coef = path.curvature_table()
    n, h = len(coef), path.spacing
    sm = s - path.length * ca.floor(s / path.length) if path.closed else s
    i = ca.fmin(ca.fmax(ca.floor(sm / h), 0), n - 1)
    grid = np.arange(max(n, 2), dtype=float)
    rows = coef if n > 1 else np.vstack([coef, coef])
    row = ca.interpolant("curvature_table", "linear", [grid], rows.ravel())(i)
    return row, s - (sm - i * h)


def table_jet(path: paths.TabulatedPath, s: ca.SX) -> ca.SX:
    """``(curv, curv', curv'', curv''')`` of a table path at ``s``: the interval polynomial
    ``curv(i h + u) = sum_m c_m u^m`` of the interval that holds ``s``
    (``TabulatedPath.curvature_table``, the same C^3 Hermite polynomials the Python loop
    and the compiled rollout evaluate)."""
    row, sref = table_row(path, s)
    return polynomial_jet(row, s - sref)
