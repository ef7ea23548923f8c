"""The Stanley controller (Hoffmann et al. 2007, as in PythonRobotics) on the front-axle
image of the path, with an integral, followed by the low-level loops.

Stanley is a *front-axle* law: with ``e`` the cross-track error of the front point
``F = P + l (cos psi, sin psi)`` (the *nominal* wheelbase) and ``theta_e`` its heading
error, ``beta_ref = -theta_e - atan(k e / (k_soft + v1))``.  Run against the path
itself it puts F on the path, and P, whose distance d the paper's problem and the
tables score, runs ``R - sqrt(R^2 - l^2)`` inside a circle (12 cm on the 5 m circle).
Here the error is **transformed to the scored point**: F is regulated onto the path's
front-axle image ``c(sigma) = Q(sigma) + l T(sigma)``, the curve F traces when P is
on the path with theta = 0 (so ``e = 0, theta_e = 0`` is exactly ``d = 0, theta =
0``).  The image's tangent is ``T + l curv N``, heading ``heading(sigma) + atan(l
curv(sigma))``: at zero error Stanley commands ``atan(l curv)``, the **curvature
feed-forward**, by construction.  Integral: ``- k_i int e`` on the steering
(:class:`~.integral.Integrator`, zone :data:`E_INT`, cap :data:`BETA_INT_MAX`); with
the wrong l the steady steering ``atan(l curv)`` is off and the integral removes the
offset.  ``k, k_soft, k_i`` from :mod:`.tuning`; speed set point ``v1*(t)``.
"""

from __future__ import annotations

import math

import numpy as np

from runtime.studies.compare.integral import Integrator
from runtime.studies.compare.knowledge import BETA_MAX, Knowledge, Measurement
from runtime.studies.compare.tracker import SteeringTracker

#: Default cross-track gain [1/s], softening speed [m/s], integral gain [1/(m s)].
K, K_SOFT, K_I = 4.0, 1.0, 0.0
#: Integral zone [m] and cap of its steering share [rad].
E_INT, BETA_INT_MAX = 0.3, 0.3
#: Gauss-Newton iterations of the projection on the image curve.
_ITERATIONS = 4


class Stanley(SteeringTracker):
    name = "stanley"

    def __init__(self, know: Knowledge, k: float = K, k_soft: float = K_SOFT, k_i: float = K_I):
        super().__init__(know)
        if not (k > 0 and k_soft >= 0 and math.isfinite(k) and math.isfinite(k_soft)):
            raise ValueError(f"k={k!r}, k_soft={k_soft!r}: need k > 0, k_soft >= 0, finite")
        self.k, self.k_soft = float(k), float(k_soft)
        self.integ = Integrator(know.Ts, k_i, E_INT, BETA_INT_MAX)
        self._sigma = 0.0
        self._e: list[float] = []

    def reset(self, m: Measurement) -> None:
        super().reset(m)
        self.integ.reset()
        self._sigma = m.s
        self._e = []

    def image_error(self, x: float, y: float, psi: float) -> tuple[float, float]:
        """``(e, theta_e)`` of F against the front-axle image of the path."""
        l, frame = self.l, self.geo.frame
        fx, fy = x + l * math.cos(psi), y + l * math.sin(psi)
        sigma = self._sigma
        for _ in range(_ITERATIONS):
            qx, qy, tx, ty, heading, curv = frame(sigma)
            cx, cy = qx + l * tx, qy + l * ty
            # c' = T + l curv N, N = (-ty, tx)
            dx, dy = tx - l * curv * ty, ty + l * curv * tx
            step = ((fx - cx) * dx + (fy - cy) * dy) / (dx * dx + dy * dy)
            sigma = self.geo.clamp(sigma + step)
            if abs(step) < 1e-9:
                break
        qx, qy, tx, ty, heading, curv = frame(sigma)
        cx, cy = qx + l * tx, qy + l * ty
        dx, dy = tx - l * curv * ty, ty + l * curv * tx
        norm = math.hypot(dx, dy)
        e = ((fx - cx) * -dy + (fy - cy) * dx) / norm
        self._sigma = sigma
        theta_e = math.remainder(psi - heading - math.atan(l * curv), 2 * math.pi)
        return e, theta_e

    def steering(self, m: Measurement) -> float:
        e, theta_e = self.image_error(m.x, m.y, m.psi)
        self._e.append(e)
        beta = -theta_e - math.atan(self.k * e / (self.k_soft + max(m.v1, 0.0)))
        beta -= self.integ.term
        self.integ.update(e, abs(beta) >= BETA_MAX)
        return min(max(beta, -BETA_MAX), BETA_MAX)

    def stats(self) -> dict:
        """``front_axle_e``: F's error against the image curve (the point Stanley
        regulates), as an array over the calls; the integral's final state."""
        return {"front_axle_e": np.asarray(self._e), "integral_final": self.integ.z}
