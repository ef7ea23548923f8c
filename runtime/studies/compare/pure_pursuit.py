"""Pure pursuit with a speed-dependent look-ahead, curvature feed-forward and an integral,
followed by the low-level loops.

Geometry (Coulter 1992; PythonRobotics, F1TENTH, Autoware): the rear-axle point P is
steered onto the arc through the look-ahead point G on the path at distance
``L_d = L0 + k_ld v1``: curvature ``kappa_pp = 2 sin(alpha) / L_d``, ``alpha`` the
bearing of G from the heading, and ``beta_ref = atan(l kappa)`` with the *nominal*
wheelbase.

Curvature feed-forward: at zero error pure pursuit commands ``kappa_0 = 2 sin(alpha_0)
/ L_d``, ``alpha_0`` the bearing of the same look-ahead distance from Q(s) along the
path's tangent: the path's curvature averaged over the look-ahead (exact on a circle,
late on a varying curvature).  With feed-forward the command is ``curv(s) + (kappa_pp -
kappa_0)``: the local curvature plus pure pursuit's correction of the deviation.
Integral: ``- k_i int d`` on the curvature command (:class:`~.integral.Integrator`,
zone :data:`D_INT`, cap :data:`KAPPA_INT_MAX`); ``k_i = 0`` is plain pure pursuit with
feed-forward.  Speed set point ``v1*(t)``.  ``k_ld, L0, k_i`` from :mod:`.tuning`.
"""

from __future__ import annotations

import math

from runtime.studies.compare.integral import Integrator
from runtime.studies.compare.knowledge import BETA_MAX, Knowledge, Measurement
from runtime.studies.compare.tracker import SteeringTracker

#: Default look-ahead gain [s], minimum look-ahead [m], integral gain [1/(m^2 s)].
K_LD, L0, K_I = 0.2, 1.0, 0.0
#: Integral zone [m] and cap of its curvature share [1/m].
D_INT, KAPPA_INT_MAX = 0.3, 0.2


class PurePursuit(SteeringTracker):
    name = "pure_pursuit"

    def __init__(self, know: Knowledge, k_ld: float = K_LD, L0: float = L0, k_i: float = K_I,
                 feedforward: bool = True):
        super().__init__(know)
        if not (k_ld >= 0 and L0 > 0 and math.isfinite(k_ld) and math.isfinite(L0)):
            raise ValueError(f"k_ld={k_ld!r}, L0={L0!r}: need k_ld >= 0, L0 > 0, finite")
        self.k_ld, self.L0 = float(k_ld), float(L0)
        self.feedforward = bool(feedforward)
        self.integ = Integrator(know.Ts, k_i, D_INT, KAPPA_INT_MAX)

    def reset(self, m: Measurement) -> None:
        super().reset(m)
        self.integ.reset()

    def steering(self, m: Measurement) -> float:
        L_d = self.L0 + self.k_ld * max(m.v1, 0.0)
        geo = self.geo
        _, gx, gy = geo.lookahead(m.x, m.y, m.s, m.d, L_d)
        kappa = 2.0 * math.sin(math.atan2(gy - m.y, gx - m.x) - m.psi) / L_d
        if self.feedforward:
            qx, qy, _, _, heading, _ = geo.frame(m.s)
            _, hx, hy = geo.lookahead(qx, qy, m.s, 0.0, L_d)
            kappa0 = 2.0 * math.sin(math.atan2(hy - qy, hx - qx) - heading) / L_d
            kappa += m.curv[0] - kappa0
        kappa -= self.integ.term
        beta = math.atan(self.l * kappa)
        at_stop = abs(beta) >= BETA_MAX
        self.integ.update(m.d, at_stop)
        return min(max(beta, -BETA_MAX), BETA_MAX)

    def stats(self) -> dict:
        return {"integral_final": self.integ.z}
