"""Online estimates the peers build from the measurements: 1/l and a yaw-rate offset.

The yaw-rate relation of the kinematic model (1),

    omega = theta' + curv s' = b v1 tan(beta),      b = 1/l,

is linear in the unknown b.  The yaw rate is not measured, but the heading of P is:
``psi = heading(s) + theta`` (the pose the localisation gives).  Both sides pass
through the same first-order filter ``H(s) = 1 / (tau_f s + 1)``, so the derivative
is never formed: with ``psi_f`` the filter state of psi, ``H[psi'] = (psi - psi_f) /
tau_f``.  With ``y = H[omega]`` and ``phi = H[v1 tan(beta)]`` the regression
``y = b phi`` holds up to the filter's transient, and the normalised gradient with
projection (Ioannou & Sun, *Robust Adaptive Control*, 4.3 and 4.10)

    bhat <- Proj_[1/l_max, 1/l_min] ( bhat + Ts gamma phi (y - bhat phi) / (1 + phi^2 / phi0^2) )

keeps bhat in the known interval (it never leaves it: the projection is the clamp
of a scalar).  It learns only while the robot turns (phi != 0); on a straight line
b does not matter.

:class:`WheelbaseEstimator` is the adaptive LQR's; the offset-free NMPC adds
:meth:`WheelbaseEstimator.residual`, the part of the filtered yaw rate the estimated
model does not explain, low-passed into a constant-disturbance estimate
(:class:`YawOffsetObserver`).  Built from the bounds of the
:class:`~.knowledge.Knowledge` only.
"""

from __future__ import annotations

import math

from runtime.studies.compare.knowledge import Knowledge, Measurement

#: Filter time constant [s] of both sides of the regression: ~25x the period of the
#: estimator's 1 kHz, 1/10 of the path loop's time constants (~1 s).
TAU_F = 0.05
#: Normalisation of the regressor [rad/s] (the yaw rate of the Section V circle is 0.6).
PHI0 = 0.5
#: Adaptation gain [1/s per (rad/s)^2 of excitation]: from the one tuning procedure.
GAMMA = 2.0


class WheelbaseEstimator:
    """Projected normalised-gradient estimate of b = 1/l from the filtered yaw rate."""

    __slots__ = ("Ts", "gamma", "tau_f", "lo", "hi", "b0", "b", "psi_f", "phi_f", "y",
                 "_psi_prev", "_psi_unwrapped")

    def __init__(self, know: Knowledge, gamma: float = GAMMA, tau_f: float = TAU_F):
        if not (gamma >= 0 and math.isfinite(gamma)):
            raise ValueError(f"gamma={gamma!r}: must be finite and >= 0")
        if not (tau_f > 0 and math.isfinite(tau_f)):
            raise ValueError(f"tau_f={tau_f!r}: must be finite and > 0")
        p = know.params
        self.Ts, self.gamma, self.tau_f = know.Ts, float(gamma), float(tau_f)
        self.lo, self.hi = 1.0 / p.l_max, 1.0 / p.l_min
        self.b0 = self.b = 1.0 / know.nominal.l  # the start: the nominal wheelbase
        self.psi_f = self.phi_f = self.y = 0.0
        self._psi_prev = self._psi_unwrapped = 0.0

    def reset(self, m: Measurement) -> None:
        self.b = self.b0
        self._psi_prev = self._psi_unwrapped = self.psi_f = m.psi
        self.phi_f = self.y = 0.0

    def update(self, m: Measurement) -> float:
        """Advance the filters and the estimate by one period; return bhat."""
        # psi from the localisation may wrap at +-pi: follow it continuously
        self._psi_unwrapped += math.remainder(m.psi - self._psi_prev, 2 * math.pi)
        self._psi_prev = m.psi
        a = self.Ts / self.tau_f
        self.y = (self._psi_unwrapped - self.psi_f) / self.tau_f
        phi = m.v1 * math.tan(m.beta)
        # forward-Euler filter states (a = 0.02: the discretisation is immaterial)
        self.psi_f += a * (self._psi_unwrapped - self.psi_f)
        phi_f = self.phi_f
        self.phi_f += a * (phi - phi_f)
        err = self.y - self.b * phi_f
        b = self.b + self.Ts * self.gamma * phi_f * err / (1.0 + (phi_f / PHI0) ** 2)
        self.b = min(max(b, self.lo), self.hi)
        return self.b

    def residual(self) -> float:
        """``y - bhat phi``: the filtered yaw rate the current estimate leaves unexplained."""
        return self.y - self.b * self.phi_f


class YawOffsetObserver:
    """Constant-disturbance estimate w of the yaw-rate channel: ``theta' = b v1 tan(beta) -
    curv s' + w``, w the residual of :class:`WheelbaseEstimator` low-passed with time
    constant ``tau_w`` (the offset-free MPC's disturbance model)."""

    __slots__ = ("Ts", "tau_w", "w")

    def __init__(self, know: Knowledge, tau_w: float):
        if not (tau_w > 0 and math.isfinite(tau_w)):
            raise ValueError(f"tau_w={tau_w!r}: must be finite and > 0")
        self.Ts, self.tau_w, self.w = know.Ts, float(tau_w), 0.0

    def reset(self) -> None:
        self.w = 0.0

    def update(self, residual: float) -> float:
        self.w += self.Ts / self.tau_w * (residual - self.w)
        return self.w
