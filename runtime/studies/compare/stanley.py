"""The Stanley controller (Hoffmann et al. 2007, as in PythonRobotics), followed by the
low-level loops.

Stanley is a *front-axle* law, which fits this front-steered robot (docs/plant.md:
the steered wheel is at F, ``l`` ahead of P along the heading): with ``e`` the
cross-track error of F and ``theta_e`` the heading error at F's closest path
point, ``beta_ref = theta_e + atan(k e / (k_soft + v1))``.  F is located with the
*nominal* wheelbase.  Consequence worth knowing when reading the tables: Stanley
puts F on the path, so on a curve of radius R the point P (whose distance d the
paper's problem and the tables measure) runs ``R - sqrt(R^2 - l^2)`` inside it
(17 cm on the 5 m circle with l = 1.3 m); :meth:`Stanley.stats` reports F's own
error.  Gains ``k, k_soft`` from :mod:`.tuning`; speed set point ``v1*(t)``.
"""

from __future__ import annotations

import math

import numpy as np

from runtime.studies.compare.knowledge import BETA_MAX, Knowledge, Measurement
from runtime.studies.compare.tracker import SteeringTracker

#: Tuned cross-track gain [1/s] and softening speed [m/s] (:mod:`.tuning`).
K, K_SOFT = 4.0, 1.0


class Stanley(SteeringTracker):
    name = "stanley"

    def __init__(self, know: Knowledge, k: float = K, k_soft: float = K_SOFT):
        super().__init__(know)
        self.k, self.k_soft = float(k), float(k_soft)
        self._s_f = None
        self._e_f: list[float] = []

    def reset(self, m: Measurement) -> None:
        super().reset(m)
        self._s_f = m.s + self.l
        self._e_f = []

    def steering(self, m: Measurement) -> float:
        xf = m.x + self.l * math.cos(m.psi)
        yf = m.y + self.l * math.sin(m.psi)
        s_f, d_f, theta_f = self.geo.project(xf, yf, m.psi, self._s_f)
        self._s_f = s_f
        self._e_f.append(d_f)
        beta = -theta_f - math.atan(self.k * d_f / (self.k_soft + max(m.v1, 0.0)))
        return min(max(beta, -BETA_MAX), BETA_MAX)

    def stats(self) -> dict:
        """``front_axle_d``: the (measured) cross-track error of F, the point Stanley
        regulates, as an array over the calls."""
        return {"front_axle_d": np.asarray(self._e_f)}
