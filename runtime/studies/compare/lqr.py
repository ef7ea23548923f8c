"""Path-frame LQR, gain-scheduled by speed, with integral action on d and curvature
feed-forward; optionally with an online wheelbase estimate.  Followed by the low-level loops.

What a control engineer fields on a car-like robot (e.g. the Apollo/Autoware lateral
LQR, Snider 2009 "Automatic Steering Methods", 2.4): the lateral error model of the
path frame linearised about the path with the *model* wheelbase ``l_m`` (the nominal
midpoint, or ``1/bhat`` of :class:`~.estimators.WheelbaseEstimator`), the steering
angle following its set point through the closed low-level steering loop modelled as
a first-order lag ``T_b`` (:func:`.nmpc.actuator_lags`):

    z' = d,   d' = v theta,   theta' = (v / l_m) (beta - beta_ff),
    (beta - beta_ff)' = ((beta_ref - beta_ff) - (beta - beta_ff)) / T_b,

``beta_ff = atan(l_m curv(s))`` the curvature feed-forward (the steady steering on a
curve), ``z`` the integral of d.  State ``x = (z, d, theta, beta - beta_ff)``, input
``u = beta_ref - beta_ff``; discretised by zero-order hold at the control period
``Ts`` (1 kHz); the discrete-time LQR ``u = -K x`` (``scipy.linalg.solve_discrete_are``)
with ``Q = diag(q_z, q_d, q_th, 0)``, ``R = 1``.  The gains are tabulated once on a
speed grid :data:`V_GRID` (and, with the estimate, on a grid of l_m over the known
interval) and interpolated linearly: gain scheduling by speed.

Practical parts, fixed for every setting: the integral runs only inside
``|d| < D_INT`` and while the set point is not at the steering stop (anti-windup:
conditional integration), and ``|K_z z|`` is capped at :data:`U_INT_MAX`; far from
the path the d fed to the LQR is limited so that the commanded approach heading is
at most :data:`THETA_APPROACH` (the linear law alone would turn a 4 m offset into a
heading past pi/2).  Speed set point ``v1*(t)``.  ``q_d, q_z, q_th`` (and the
estimator's gain) from the one tuning procedure (:mod:`.tuning`).
"""

from __future__ import annotations

import bisect
import functools
import math

import numpy as np
import scipy.linalg

from runtime.studies.compare.estimators import GAMMA, WheelbaseEstimator
from runtime.studies.compare.knowledge import BETA_MAX, Knowledge, Measurement
from runtime.studies.compare.lowlevel import LowLevel
from runtime.studies.compare.nmpc import actuator_lags
from runtime.studies.compare.tracker import Tracker

#: Speed grid of the gain schedule [m/s] (below its first point the first gains apply).
V_GRID = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0)
#: Wheelbase grid points of the adaptive version (over [l_min, l_max]).
N_L_GRID = 5
#: Default weights (Bryson: 5 cm of d, 0.1 rad of theta, 0.2 rad of steering, ...); the
#: table's values come from the tuning (:mod:`.tuning`).
Q_D, Q_Z, Q_TH = 16.0, 4.0, 4.0
#: Integral zone [m], cap of the integral's steering share [rad], approach heading [rad].
D_INT, U_INT_MAX, THETA_APPROACH = 0.3, 0.3, 0.8


@functools.lru_cache(maxsize=4096)
def lqr_gain(v: float, l_m: float, Ts: float, T_b: float, q: tuple[float, float, float]
             ) -> np.ndarray:
    """The discrete-time LQR gain ``K = (k_z, k_d, k_theta, k_beta)`` of the model above at
    speed ``v`` and model wheelbase ``l_m`` (cached: the tables of every run with the
    same settings are computed once per process)."""
    A = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, v, 0.0], [0.0, 0.0, 0.0, v / l_m],
                  [0.0, 0.0, 0.0, -1.0 / T_b]])
    B = np.array([[0.0], [0.0], [0.0], [1.0 / T_b]])
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4:] = A * Ts, B * Ts
    E = scipy.linalg.expm(M)
    Ad, Bd = E[:4, :4], E[:4, 4:]
    Q = np.diag([q[1], q[0], q[2], 0.0])
    R = np.array([[1.0]])
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad).ravel()
    return tuple(float(k) for k in K)


def _bracket(grid: list[float], x: float) -> tuple[int, float]:
    """``(i, w)``: ``x`` between ``grid[i - 1]`` and ``grid[i]`` at weight ``w`` in [0, 1]."""
    i = min(max(bisect.bisect_left(grid, x), 1), len(grid) - 1)
    w = (x - grid[i - 1]) / (grid[i] - grid[i - 1])
    return i, min(max(w, 0.0), 1.0)


class PathLQR(Tracker):
    """The LQR of the module docstring; ``adaptive=True`` adds the wheelbase estimate."""

    def __init__(self, know: Knowledge, q_d: float = Q_D, q_z: float = Q_Z, q_th: float = Q_TH,
                 adaptive: bool = False, gamma: float = GAMMA, integral: bool = True):
        super().__init__(know)
        for name, val in (("q_d", q_d), ("q_z", q_z), ("q_th", q_th)):
            if not (math.isfinite(val) and val > 0):
                raise ValueError(f"{name}={val!r}: must be finite and > 0")
        self.name = "lqr_adaptive" if adaptive else "lqr"
        self.integral = bool(integral)
        self.low = LowLevel.for_knowledge(know)
        T_b = actuator_lags()[0]
        p = know.params
        self.l_grid = (np.linspace(p.l_min, p.l_max, N_L_GRID) if adaptive
                       else np.array([know.nominal.l]))
        qs = (float(q_d), float(q_z), float(q_th))
        self._vg, self._lg = list(V_GRID), [float(x) for x in self.l_grid]
        self._K = [[lqr_gain(v, l_m, know.Ts, T_b, qs) for v in V_GRID] for l_m in self._lg]
        self.est = WheelbaseEstimator(know, gamma=gamma) if adaptive else None
        self.l_m = know.nominal.l
        self.z = 0.0
        self._set = (math.nan, math.nan)
        self._b: list[float] = []

    def gains(self, v: float, l_m: float) -> tuple[float, float, float, float]:
        """``K`` at speed ``v`` and wheelbase ``l_m``, interpolated linearly on the grid
        (clamped to its ends)."""
        vg, K = self._vg, self._K
        i, w = _bracket(vg, v)
        if len(self._lg) == 1:
            a, b = K[0][i - 1], K[0][i]
            return tuple(x + w * (y - x) for x, y in zip(a, b, strict=True))
        j, u = _bracket(self._lg, l_m)
        a0, b0, a1, b1 = K[j - 1][i - 1], K[j - 1][i], K[j][i - 1], K[j][i]
        return tuple((1 - u) * (p + w * (q - p)) + u * (r + w * (t - r))
                     for p, q, r, t in zip(a0, b0, a1, b1, strict=True))

    def reset(self, m: Measurement) -> None:
        self.low.reset()
        self.z = 0.0
        self.l_m = self.know.nominal.l
        self._b = []
        if self.est is not None:
            self.est.reset(m)

    def step(self, m: Measurement) -> tuple[float, float]:
        if self.est is not None:
            self.l_m = 1.0 / self.est.update(m)
            self._b.append(self.est.b)
        kz, kd, kth, kb = self.gains(max(m.v1, 0.0), self.l_m)
        beta_ff = math.atan(self.l_m * m.curv[0])
        d_lim = THETA_APPROACH * kth / kd
        d = min(max(m.d, -d_lim), d_lim)
        u = -(kz * self.z + kd * d + kth * m.theta + kb * (m.beta - beta_ff))
        beta_ref = beta_ff + u
        at_stop = abs(beta_ref) >= BETA_MAX
        beta_ref = min(max(beta_ref, -BETA_MAX), BETA_MAX)
        if self.integral and abs(m.d) < D_INT and not at_stop:
            z = self.z + self.know.Ts * m.d
            z_cap = U_INT_MAX / abs(kz) if kz else math.inf
            self.z = min(max(z, -z_cap), z_cap)
        self._set = (m.v_ref, beta_ref)
        return self.low.torques(m.v_ref, beta_ref, m.v1, m.beta, m.v2)

    def setpoints(self) -> tuple[float, float]:
        return self._set

    def stats(self) -> dict:
        out = {"integral_final": self.z}
        if self.est is not None:
            out["bhat"] = np.asarray(self._b)
            out["bhat_final"] = self.est.b
        return out
