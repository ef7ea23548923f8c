"""Pure pursuit with a speed-dependent look-ahead, as PythonRobotics and most
F1TENTH/Autoware stacks run it, followed by the low-level loops.

Geometry (Coulter 1992): the rear-axle point P (the paper's P) is steered onto
the arc through the look-ahead point G on the path at distance
``L_d = L0 + k_ld v1``: ``beta_ref = atan(2 l sin(alpha) / L_d)``, ``alpha`` the
bearing of G from the heading.  ``l`` is the *nominal* wheelbase (the midpoint
of [l_min, l_max]); the speed set point is the reference ``v1*(t)``.  Gains
``k_ld, L0`` from the one tuning procedure of :mod:`.tuning`.
"""

from __future__ import annotations

import math

from runtime.studies.compare.knowledge import BETA_MAX, Knowledge, Measurement
from runtime.studies.compare.tracker import SteeringTracker

#: Tuned look-ahead gain [s] and minimum look-ahead [m] (:mod:`.tuning`).
K_LD, L0 = 0.2, 1.0


class PurePursuit(SteeringTracker):
    name = "pure_pursuit"

    def __init__(self, know: Knowledge, k_ld: float = K_LD, L0: float = L0):
        super().__init__(know)
        self.k_ld, self.L0 = float(k_ld), float(L0)

    def steering(self, m: Measurement) -> float:
        L_d = self.L0 + self.k_ld * max(m.v1, 0.0)
        _, gx, gy = self.geo.lookahead(m.x, m.y, m.s, m.d, L_d)
        alpha = math.atan2(gy - m.y, gx - m.x) - m.psi
        beta = math.atan2(2.0 * self.l * math.sin(alpha), L_d)
        return min(max(beta, -BETA_MAX), BETA_MAX)
