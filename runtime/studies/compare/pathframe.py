"""Scalar path geometry for the controllers: the frame at s, the pose of measured path
coordinates, a look-ahead point.  Built on :class:`runtime.sim.geometry.JetTable`
(exact to rounding for position and heading, ~1 us per call)."""

from __future__ import annotations

import math

from runtime.sim import paths
from runtime.sim.geometry import JetTable, fast_geometry


class PathFrame:
    """Position, tangent and heading of a known path at arc length s."""

    def __init__(self, path: paths.Path):
        self.path = path
        self.table = JetTable(path)
        self.length = path.length
        self.closed = path.closed
        # The last node of the jet table sits at the end; stay a node short of it.
        self.s_hi = (self.length - 2e-3 if (math.isfinite(self.length) and not self.closed)
                     else math.inf)
        self._project = fast_geometry(path).project

    def clamp(self, s: float) -> float:
        return min(max(s, 0.0), self.s_hi) if math.isfinite(self.s_hi) else s

    def frame(self, s: float) -> tuple[float, float, float, float, float, float]:
        """``(Qx, Qy, Tx, Ty, heading, curv)`` at ``s`` (clamped to an open path's ends)."""
        return self.table.frame(self.clamp(s))

    def pose(self, s: float, d: float, theta: float) -> tuple[float, float, float]:
        """World pose of P for path coordinates ``(s, d, theta)``."""
        qx, qy, tx, ty, ph, _ = self.frame(s)
        return qx - d * ty, qy + d * tx, ph + theta

    def project(self, x: float, y: float, psi: float, s_guess: float | None
                ) -> tuple[float, float, float]:
        """``(s, d, theta)`` of a point; past the end of an open path, relative to the
        path's end tangent extended as a straight line (as trackers treat a path's end)."""
        if math.isfinite(self.s_hi) and s_guess is not None and s_guess > self.s_hi - 0.5:
            qx, qy, tx, ty, ph, _ = self.frame(self.s_hi)
            ex, ey = x - qx, y - qy
            along = ex * tx + ey * ty
            if along >= 0.0:
                return (self.s_hi + along, -ex * ty + ey * tx,
                        math.remainder(psi - ph, 2 * math.pi))
        return self._project(x, y, psi, s_guess)

    def lookahead(self, x: float, y: float, s: float, d: float, dist: float
                  ) -> tuple[float, float, float]:
        """The path point ahead of ``s`` at Euclidean distance ``dist`` from (x, y).

        Secant iterations on ``|Q(s_t) - P| = dist`` from ``s + sqrt(dist^2 - d^2)``
        (the exact answer on a straight path); an open path's end point if it is
        closer.  Returns ``(s_t, Qx, Qy)``.
        """
        s_t = s + math.sqrt(max(dist * dist - d * d, 0.01 * dist * dist))
        frame = self.frame
        for _ in range(8):
            s_c = self.clamp(s_t)
            qx, qy, tx, ty, _, _ = frame(s_c)
            ex, ey = qx - x, qy - y
            r = math.hypot(ex, ey)
            g = r - dist
            if abs(g) < 1e-6 or (s_c != s_t and g < 0):
                return s_c, qx, qy
            slope = (ex * tx + ey * ty) / r if r > 0 else 1.0
            s_t -= g / slope if slope > 0.2 else g
        s_c = self.clamp(s_t)
        qx, qy, *_ = frame(s_c)
        return s_c, qx, qy
