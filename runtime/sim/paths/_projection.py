"""Projection of a pose on a path: the paper's path coordinates ``(s, d, theta)``.

:func:`path_coordinates` is :meth:`Path.project <runtime.sim.paths.Path.project>`
for every path: the closest point comes from the path's ``_foot``, then the pose
is checked against the tube ``|d| < R`` of Section II.  :func:`_newton_foot` is the
closest-point iteration of the paths without a closed form (Newton on the tangent
condition).
"""

from __future__ import annotations

import math

import numpy as np

from runtime.sim.paths._common import wrap_angle

#: Tangent-condition tolerance of :meth:`Path.project`, relative to max(1 m, |P|).
PROJECTION_TOL = 1e-13


class PathProjectionError(ValueError):
    """The pose has no path coordinates: farther than ``R`` from the path, beyond
    the end of an open path, or the closest-point iteration did not converge."""

    def __init__(self, message: str, distance: float = math.nan, R: float = math.nan):
        super().__init__(message)
        self.distance = distance
        self.R = R


def path_coordinates(path, x: float, y: float, psi: float,
                     s_guess: float | None = None) -> tuple[float, float, float]:
    """``(s, d, theta)`` of the pose ``(x, y, psi)`` on ``path`` (see :meth:`Path.project`)."""
    values = np.array([x, y, psi] + ([] if s_guess is None else [s_guess]), dtype=float)
    if not np.all(np.isfinite(values)):
        raise ValueError(f"project(x={x!r}, y={y!r}, psi={psi!r}, s_guess={s_guess!r}): "
                         "arguments must be finite")
    s, qx, qy, phi, _ = path._foot(float(x), float(y),
                                   None if s_guess is None else float(s_guess))
    ex, ey = x - qx, y - qy
    distance = math.hypot(ex, ey)
    if not distance < path.R:
        raise PathProjectionError(
            f"pose ({x:.6g}, {y:.6g}) is {distance:.6g} m from the path, not closer "
            f"than R = {path.R:.6g} m = 1/max|curv|: path coordinates undefined",
            distance=distance, R=path.R)
    d = -math.sin(phi) * ex + math.cos(phi) * ey
    return float(s), float(d), float(wrap_angle(psi - phi))


def _tangent_residual(x, y, qx, qy, phi) -> float:
    """``(P - Q) . T`` relative to ``max(1 m, |P|)``: zero at the closest point."""
    return abs((x - qx) * math.cos(phi) + (y - qy) * math.sin(phi)) / max(1.0, math.hypot(x, y))


def _newton_foot(frame, x, y, s0, max_iter=30):
    """Newton on the tangent condition ``g(s) = (P - Q(s)) . T(s) = 0``.

    ``g'(s) = -(1 - curv d)``, negative inside the tube ``|d| < R``; outside it a
    plain gradient step is taken.  Once the residual is below
    :data:`PROJECTION_TOL` one more step is taken (quadratic convergence takes
    it to rounding).  Returns ``(s, qx, qy, phi, curv, converged)``.
    """
    s, polished = s0, False
    for _ in range(max_iter):
        qx, qy, phi, curv = frame(s)
        ex, ey = x - qx, y - qy
        c, sn = math.cos(phi), math.sin(phi)
        if _tangent_residual(x, y, qx, qy, phi) <= PROJECTION_TOL:
            if polished:
                return s, qx, qy, phi, curv, True
            polished = True
        slope = 1.0 - curv * (-sn * ex + c * ey)
        g = ex * c + ey * sn
        s = s + (g / slope if slope > 0.2 else g)
    qx, qy, phi, curv = frame(s)
    return s, qx, qy, phi, curv, _tangent_residual(x, y, qx, qy, phi) <= PROJECTION_TOL
