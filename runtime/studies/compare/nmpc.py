"""Offset-free nonlinear MPC on the kinematic-plus-actuator model (CasADi ``nlpsol`` +
IPOPT), with its computation delay, followed by the low-level loops.

Model (path frame; ``bhat`` the online estimate of b = 1/l of
:class:`~.estimators.WheelbaseEstimator`, ``w`` the constant yaw-rate disturbance of
:class:`~.estimators.YawOffsetObserver`, both parameters of the NLP):

    s' = v1 cos(theta) / (1 - curv d)       d' = v1 sin(theta)
    theta' = bhat v1 tan(beta) + w - curv s'
    beta' = (beta_cmd - beta) / T_beta      v1' = (v_cmd - v1) / T_v

the actuators being the closed low-level loops of :mod:`.lowlevel` as first-order
lags (:func:`actuator_lags`: the time to 63 % of a set-point step of the nominal
loops).  Offset-free: ``w`` is the part of the measured (filtered) yaw rate that the
model with ``bhat`` does not explain, so at a steady state the model's yaw rate is the
robot's and the plan's steady state is the robot's (on a constant curvature, d -> 0
whatever l is); ``bhat`` keeps the model right on a varying curvature, where a
constant w alone lags.  Inputs: the set points ``(beta_cmd, v_cmd)`` the low-level
loops track at 1 kHz between MPC updates (zero-order hold).  The curvature along the
horizon is a parameter, taken at the arc lengths the previous solution predicted.

Optimal control problem (multiple shooting, one RK4 step per interval, ``N``
intervals of ``dt``; defaults :data:`HORIZON`, :data:`DT`: 1 s ahead):

    min  sum_k  q_d d_k^2 + q_th theta_k^2 + q_v (v1_k - v*_k)^2
              + r_b (beta_cmd_k - atan(curv_k / bhat))^2
              + r_db (beta_cmd_k - beta_cmd_{k-1})^2 / dt^2 + r_v (v_cmd_k - v*_k)^2
         + terminal 10 (q_d d_N^2 + q_th theta_N^2)
    s.t. the model, x_0 = the predicted state, |beta_k|, |beta_cmd_k| <= BETA_MAX,
         |theta_k| <= 1.2, 0 <= v_cmd_k <= 1.25 v*_k

**Computation delay: one solve late.**  The update at t_k uses the measurement of t_k,
and its solution is applied from t_k + dt to t_k + 2 dt (while it is computed the
set points of the previous solve hold): a fixed delay of one MPC period, whatever
the solve took (its measured CPU time, a few ms, is reported, and fits the period
with margin).  The NLP therefore starts from the state predicted at t_k + dt by the
same model under the set points already committed for [t_k, t_k + dt) (the usual
delay compensation).  Warm start: the previous primal solution shifted by one
interval, and its multipliers (``warm_start_init_point``).  A failed solve (IPOPT
status other than solved / solved to acceptable level) keeps the previous plan
shifted and is counted.  ``q_d, r_db`` and the observer's ``tau_w`` from the one
tuning procedure (:mod:`.tuning`).
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from runtime.sim.geometry import fast_geometry
from runtime.studies.compare.estimators import GAMMA, WheelbaseEstimator, YawOffsetObserver
from runtime.studies.compare.knowledge import BETA_MAX, Knowledge, Measurement
from runtime.studies.compare.lowlevel import OMEGA_B, OMEGA_V, ZETA_B, LowLevel
from runtime.studies.compare.pathframe import PathFrame
from runtime.studies.compare.tracker import Tracker

#: Intervals and interval length [s] of the horizon (1 s: 3 m at 3 m/s).
HORIZON, DT = 20, 0.05
#: Weights: path error, heading, speed, steering deviation from the curvature
#: feed-forward, steering-command rate, speed command.  ``q_d`` and ``r_db`` are tuned
#: (:mod:`.tuning`); the others by Bryson's rule on acceptable deviations of 0.3 rad,
#: 0.3 m/s, 3 rad (steering vs feed-forward: loose) and 3 m/s.
WEIGHTS = dict(q_d=10.0, q_th=10.0, q_v=10.0, r_b=0.1, r_db=1.0, r_v=0.1)
IPOPT_OPTIONS = {"print_level": 0, "sb": "yes", "max_iter": 100, "tol": 1e-6,
                 "acceptable_tol": 1e-4, "warm_start_init_point": "yes",
                 "warm_start_bound_push": 1e-6, "warm_start_mult_bound_push": 1e-6,
                 "mu_init": 1e-3}
#: Upper bound of the speed command, relative to v*(t) (the plan may not ask the speed
#: loop for more than this to make up for the modelled lag).
V_CMD_FACTOR = 1.25
#: Time constant [s] of the yaw-rate disturbance observer (default; :mod:`.tuning`).
TAU_W = 0.5
_OK = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def actuator_lags() -> tuple[float, float]:
    """``(T_beta, T_v)``: 63 % rise times of the nominal steering PD and speed PI loops.

    Steering ``s^2 + 2 zeta w s + w^2`` (step of the set point, derivative on the
    measurement); speed ``(2 zeta w s + w^2) / (s + w)^2``.  From the analytic step
    responses, by bisection."""
    w, z = OMEGA_B, ZETA_B
    wd = w * math.sqrt(1 - z * z)

    def beta_step(t):
        return 1 - math.exp(-z * w * t) * (math.cos(wd * t) + z * w / wd * math.sin(wd * t))

    def v_step(t):
        return 1 - math.exp(-OMEGA_V * t) * (1 - OMEGA_V * t)

    def rise(fn, hi):
        lo = 0.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fn(mid) < 1 - math.exp(-1) else (lo, mid)
        return 0.5 * (lo + hi)

    return rise(beta_step, 1.0), rise(v_step, 1.0)


def model_step(dt: float) -> ca.Function:
    """``F(x, u, curv, b, w)``: one RK4 step of length ``dt`` of the model (docstring)."""
    T_b, T_v = actuator_lags()
    x = ca.SX.sym("x", 5)
    u = ca.SX.sym("u", 2)
    k = ca.SX.sym("curv")
    b = ca.SX.sym("b")
    w = ca.SX.sym("w")
    s_dot = x[4] * ca.cos(x[2]) / (1 - k * x[1])
    f = ca.vertcat(s_dot, x[4] * ca.sin(x[2]), b * x[4] * ca.tan(x[3]) + w - k * s_dot,
                   (u[0] - x[3]) / T_b, (u[1] - x[4]) / T_v)
    fc = ca.Function("f", [x, u, k, b, w], [f])
    k1 = fc(x, u, k, b, w)
    k2 = fc(x + dt / 2 * k1, u, k, b, w)
    k3 = fc(x + dt / 2 * k2, u, k, b, w)
    k4 = fc(x + dt * k3, u, k, b, w)
    return ca.Function("F", [x, u, k, b, w], [x + dt / 6 * (k1 + 2 * (k2 + k3) + k4)])


def build_nlp(N: int = HORIZON, dt: float = DT, weights: dict | None = None):
    """The NLP solver and its bounds (a dict): decision vector ``[X_0..X_N, U_0..U_N-1]``
    with ``X = (s, d, theta, beta, v1)``, ``U = (beta_cmd, v_cmd)``; parameters
    ``[curv_0..curv_N-1, v*_0..v*_N, beta_cmd_prev, bhat, w]``."""
    w = dict(WEIGHTS if weights is None else weights)
    F = model_step(dt)
    X = [ca.SX.sym(f"X{i}", 5) for i in range(N + 1)]
    U = [ca.SX.sym(f"U{i}", 2) for i in range(N)]
    P = ca.SX.sym("P", N + (N + 1) + 3)
    curv, vref, b_prev = P[:N], P[N:2 * N + 1], P[2 * N + 1]
    bhat, dist = P[2 * N + 2], P[2 * N + 3]
    J, g = 0, []
    prev = b_prev
    for i in range(N):
        xi, ui = X[i], U[i]
        J += (w["q_d"] * xi[1]**2 + w["q_th"] * xi[2]**2 + w["q_v"] * (xi[4] - vref[i])**2
              + w["r_b"] * (ui[0] - ca.atan(curv[i] / bhat))**2
              + w["r_db"] * ((ui[0] - prev) / dt)**2 + w["r_v"] * (ui[1] - vref[i])**2)
        prev = ui[0]
        g.append(X[i + 1] - F(xi, ui, curv[i], bhat, dist))
    J += 10 * (w["q_d"] * X[N][1]**2 + w["q_th"] * X[N][2]**2)
    wvec = ca.vertcat(*X, *U)
    solver = ca.nlpsol("nmpc", "ipopt", {"x": wvec, "f": J, "g": ca.vertcat(*g), "p": P},
                       {"ipopt": IPOPT_OPTIONS, "print_time": False, "expand": True})
    big = 1e3
    x_lo = [-big, -big, -1.2, -BETA_MAX, 0.0]
    x_hi = [big, big, 1.2, BETA_MAX, big]
    lbx = np.array(x_lo * (N + 1) + [-BETA_MAX, 0.0] * N, dtype=float)
    ubx = np.array(x_hi * (N + 1) + [BETA_MAX, big] * N, dtype=float)
    return {"solver": solver, "lbx": lbx, "ubx": ubx, "ng": 5 * N, "N": N, "dt": dt, "F": F}


class NMPC(Tracker):
    """The offset-free MPC of the module docstring.  ``offset_free=False`` drops the
    estimates (bhat = 1/l nominal, w = 0: the nominal-model MPC); ``delay=False``
    applies each solution at the sample it was computed for (no computation delay)."""

    name = "nmpc_offset_free"
    implementation = "Python + CasADi/IPOPT"

    def __init__(self, know: Knowledge, N: int = HORIZON, dt: float = DT,
                 weights: dict | None = None, tau_w: float = TAU_W, gamma: float = GAMMA,
                 offset_free: bool = True, delay: bool = True):
        super().__init__(know)
        self.nlp = build_nlp(N, dt, weights)
        self.N, self.dt = N, dt
        self.every = max(1, round(dt / know.Ts))
        self.low = LowLevel.for_knowledge(know)
        self.offset_free, self.delay = bool(offset_free), bool(delay)
        if not self.offset_free:
            self.name = "nmpc"
        self.est = WheelbaseEstimator(know, gamma=gamma)
        self.obs = YawOffsetObserver(know, tau_w)
        self.curvature = None
        self._calls = 0
        self._u = (0.0, 0.0)
        self._pending: tuple[float, float] | None = None
        self.solve_s: list[float] = []
        self.solve_cpu_s: list[float] = []
        self.iters: list[int] = []
        self.failures: list[str] = []
        self.applied_at: list[tuple[float, float]] = []  # (t of the solve, t applied)

    @property
    def rate_hz(self) -> float:
        return 1.0 / (self.every * self.know.Ts)

    def reset(self, m: Measurement) -> None:
        self.curvature = fast_geometry(self.know.path).curvature
        self._clamp = PathFrame(self.know.path).clamp
        N = self.N
        self._w = None
        self._lam_x = self._lam_g = None
        self._s_pred = m.s + m.v_ref * self.dt * np.arange(N + 1)
        self._u = (m.beta, m.v_ref)
        self._pending = None
        self._t_pending = math.nan
        self._calls = 0
        self.low.reset()
        self.est.reset(m)
        self.obs.reset()
        self.applied_at = []

    def _estimates(self) -> tuple[float, float]:
        if self.offset_free:
            return self.est.b, self.obs.w
        return self.est.b0, 0.0

    def _solve(self, m: Measurement) -> tuple[float, float]:
        N, dt, nlp = self.N, self.dt, self.nlp
        b, w = self._estimates()
        x0 = np.array([m.s, m.d, m.theta, min(max(m.beta, -BETA_MAX), BETA_MAX),
                       max(m.v1, 0.0)])
        t0 = m.t
        if self.delay:
            # the set points of [t, t + dt) are committed: start the plan at t + dt
            x0 = np.asarray(nlp["F"](x0, self._u, self.curvature(self._clamp(m.s))[0], b, w)
                            ).ravel()
            x0[3] = min(max(x0[3], -BETA_MAX), BETA_MAX)
            x0[4] = max(x0[4], 0.0)
            x0[2] = min(max(x0[2], -1.2), 1.2)
            t0 = m.t + dt
        s_pred = self._s_pred - self._s_pred[0] + x0[0]
        curv = [self.curvature(self._clamp(si))[0] for si in s_pred[:N]]
        vref = [self.know.speed(t0 + i * dt)[0] for i in range(N + 1)]
        p = np.array(curv + vref + [self._u[0], b, w])
        lbx, ubx = nlp["lbx"].copy(), nlp["ubx"].copy()
        lbx[:5] = ubx[:5] = x0
        ubx[5 * (N + 1) + 1::2] = V_CMD_FACTOR * np.array(vref[:N])
        if self._w is None:
            xs = np.column_stack([s_pred, np.full(N + 1, x0[1]), np.full(N + 1, x0[2]),
                                  np.full(N + 1, x0[3]), np.array(vref)])
            us = np.column_stack([np.full(N, x0[3]), vref[:N]])
            w0 = np.concatenate([xs.ravel(), us.ravel()])
            args = {}
        else:
            w0, args = self._w, {"lam_x0": self._lam_x, "lam_g0": self._lam_g}
        w0 = np.clip(w0, lbx, ubx)
        w0[:5] = x0
        tw, tc = time.perf_counter(), time.thread_time()
        sol = nlp["solver"](x0=w0, p=p, lbx=lbx, ubx=ubx, lbg=0, ubg=0, **args)
        self.solve_s.append(time.perf_counter() - tw)
        self.solve_cpu_s.append(time.thread_time() - tc)
        st = nlp["solver"].stats()
        self.iters.append(int(st["iter_count"]))
        wsol = np.asarray(sol["x"]).ravel()
        if st["return_status"] not in _OK or not np.all(np.isfinite(wsol)):
            self.failures.append(f"t = {m.t:.3g} s: {st['return_status']}")
            if self._w is None:
                return (x0[3], vref[0])
            wsol = self._w
        X = wsol[:5 * (N + 1)].reshape(N + 1, 5)
        U = wsol[5 * (N + 1):].reshape(N, 2)
        # shifted guess for the next solve
        Xs = np.vstack([X[1:], X[-1:]])
        Us = np.vstack([U[1:], U[-1:]])
        self._w = np.concatenate([Xs.ravel(), Us.ravel()])
        self._s_pred = Xs[:, 0]
        lx = np.asarray(sol["lam_x"]).ravel()
        lxx, lxu = lx[:5 * (N + 1)].reshape(N + 1, 5), lx[5 * (N + 1):].reshape(N, 2)
        self._lam_x = np.concatenate([np.vstack([lxx[1:], lxx[-1:]]).ravel(),
                                      np.vstack([lxu[1:], lxu[-1:]]).ravel()])
        lg = np.asarray(sol["lam_g"]).ravel().reshape(N, 5)
        self._lam_g = np.vstack([lg[1:], lg[-1:]]).ravel()
        return (float(U[0, 0]), float(U[0, 1]))

    def step(self, m: Measurement) -> tuple[float, float]:
        self.est.update(m)
        self.obs.update(self.est.residual())
        self.updated = self._calls % self.every == 0
        if self.updated:
            if self.delay:
                if self._pending is not None:  # the previous solve's set points start now
                    self._u = self._pending
                    self.applied_at.append((self._t_pending, m.t))
                self._pending, self._t_pending = self._solve(m), m.t
            else:
                self._u = self._solve(m)
                self.applied_at.append((m.t, m.t))
        self._calls += 1
        b_cmd, v_cmd = self._u
        return self.low.torques(v_cmd, b_cmd, m.v1, m.beta, m.v2)

    def setpoints(self) -> tuple[float, float]:
        return self._u[1], self._u[0]

    def stats(self) -> dict:
        return {"solve_s": np.asarray(self.solve_s), "solve_cpu_s": np.asarray(self.solve_cpu_s),
                "iterations": np.asarray(self.iters),
                "failures": list(self.failures), "bhat_final": self.est.b,
                "w_final": self.obs.w}
