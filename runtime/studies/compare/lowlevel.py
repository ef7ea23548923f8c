"""Low-level loops of the geometric trackers and the MPC: set points -> torques.

PI on the speed of P (drive torque) and PD on the steering angle (steering
torque), run every base period ``Ts`` (1 kHz).  The gains come from pole
placement on the *nominal* actuator models (:class:`~.knowledge.Nominal`, the
midpoints of the known intervals), once, for every scenario:

* speed: ``m v1' = tau1 / r`` (straight driving, beta = 0): the PI
  ``tau1 = kp e + ki int(e)`` places both closed-loop poles at ``-omega_v``
  (``zeta_v = 1``): ``kp = 2 zeta_v omega_v m r``, ``ki = omega_v^2 m r``;
* steering: ``I_s beta'' = tau2``: the PD ``tau2 = kp (beta_ref - beta) - kd v2``
  (derivative on the measurement, no kick from a set-point step) gives
  ``s^2 + 2 zeta_b omega_b s + omega_b^2``: ``kp = omega_b^2 I_s``,
  ``kd = 2 zeta_b omega_b I_s``.

Bandwidths (:data:`OMEGA_V`, :data:`OMEGA_B`): the usual cascade rule, the inner
steering loop about ten times faster than the outer path loop (a geometric
tracker's path bandwidth is ~ v / L_d ~ 1-3 rad/s here), and both far below the
sample rate (``omega Ts <= 0.03`` at 1 kHz, so the discretisation does not
matter).  Anti-windup under a torque limit: the integrator is frozen while the
drive torque is limited and the error would push it further (conditional
integration).
"""

from __future__ import annotations

import dataclasses
import math

from runtime.studies.compare.knowledge import Nominal

#: Speed-loop bandwidth [rad/s] and damping (both poles at -4 rad/s).
OMEGA_V, ZETA_V = 4.0, 1.0
#: Steering-loop natural frequency [rad/s] (5 Hz) and damping (~5 % overshoot).
OMEGA_B, ZETA_B = 2 * math.pi * 5.0, 0.7


@dataclasses.dataclass(frozen=True)
class LowLevelGains:
    kp_v: float
    ki_v: float
    kp_b: float
    kd_b: float

    @classmethod
    def from_nominal(cls, nom: Nominal, omega_v: float = OMEGA_V, zeta_v: float = ZETA_V,
                     omega_b: float = OMEGA_B, zeta_b: float = ZETA_B) -> LowLevelGains:
        """Pole placement on the nominal models (module docstring)."""
        return cls(kp_v=2 * zeta_v * omega_v * nom.m * nom.r, ki_v=omega_v**2 * nom.m * nom.r,
                   kp_b=omega_b**2 * nom.I_s, kd_b=2 * zeta_b * omega_b * nom.I_s)


class LowLevel:
    """PI speed loop and PD steering loop with a per-channel torque limit."""

    __slots__ = ("g", "Ts", "lim1", "lim2", "integ")

    def __init__(self, gains: LowLevelGains, Ts: float, tau_max: tuple[float, float]):
        self.g, self.Ts = gains, Ts
        self.lim1, self.lim2 = tau_max
        self.integ = 0.0

    @classmethod
    def for_knowledge(cls, know) -> LowLevel:
        """The loops of a peer built from ``know`` (its nominal model, period and limits)."""
        return cls(LowLevelGains.from_nominal(know.nominal), know.Ts, know.tau_max)

    def reset(self) -> None:
        self.integ = 0.0

    def torques(self, v_ref: float, beta_ref: float, v1: float, beta: float, v2: float
                ) -> tuple[float, float]:
        g, lim1, lim2 = self.g, self.lim1, self.lim2
        e = v_ref - v1
        tau1 = g.kp_v * e + g.ki_v * self.integ
        if tau1 > lim1:
            tau1 = lim1
            if e < 0:
                self.integ += e * self.Ts
        elif tau1 < -lim1:
            tau1 = -lim1
            if e > 0:
                self.integ += e * self.Ts
        else:
            self.integ += e * self.Ts
        tau2 = g.kp_b * (beta_ref - beta) - g.kd_b * v2
        tau2 = min(max(tau2, -lim2), lim2)
        return tau1, tau2
