"""The closed loop of the comparison: the true robot, the sensors, any :class:`Tracker`.

The one place that holds the true robot (:class:`runtime.sim.plant.RobotParams`,
through :class:`runtime.sim.plant.Plant`): the controller is built from a
:class:`~.knowledge.Knowledge` and sees only :class:`~.knowledge.Measurement`.

Every ``Ts`` (1 kHz): the true pose is projected on the path (the localisation),
the measurement is formed (plus held Gaussian noise on ``(s, d, theta, beta, v1,
v2)`` if the case asks for it, the same draws for every controller), the
controller is called and timed, its torques are limited to the actuator's
``tau_max`` and held (zero-order hold) while the world-frame plant is integrated
by RK4 in ``Ts / dt`` steps.  The run stops, with a status and a reason, when the
true state leaves the paper's domain (``|d| >= R`` where the projection ends,
``|theta|`` or ``|beta| >= pi/2``), when the controller refuses or fails, or at
the end of an open path.  Every sample is recorded.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

from runtime.sim import paths
from runtime.sim.geometry import NonFinitePose, fast_geometry
from runtime.sim.loop import world_pose
from runtime.sim.plant import Plant
from runtime.studies.compare.cases import Case
from runtime.studies.compare.knowledge import Knowledge, Measurement
from runtime.studies.compare.pathframe import PathFrame
from runtime.studies.compare.tracker import Tracker

HALF_PI = 0.5 * math.pi
#: Recorded channels, one value per sample.
CHANNELS = ("t", "s", "d", "theta", "beta", "v1", "v2", "x", "y", "psi", "curv", "v_ref",
            "tau1", "tau2", "tau1_demand", "tau2_demand", "v_set", "beta_set", "step_ns",
            "updated")
#: Statuses; the first two count as a completed run.
COMPLETED, END_OF_PATH = "completed", "end_of_path"
LEFT_DOMAIN, REFUSED, FAILED, NONFINITE = "left_domain", "refused", "failed", "nonfinite"


@dataclasses.dataclass
class Run:
    """One controller on one case: the recorded samples, how it ended, its stats."""

    controller: str
    case: str
    status: str
    reason: str
    data: dict[str, np.ndarray]
    stats: dict
    rate_hz: float
    wall_s: float

    @property
    def completed(self) -> bool:
        return self.status in (COMPLETED, END_OF_PATH)


class _Stop(Exception):
    def __init__(self, status: str, reason: str):
        super().__init__(reason)
        self.status, self.reason = status, reason


def knowledge(case: Case) -> Knowledge:
    """What the controllers of ``case`` are told (no true robot in it)."""
    sc = case.scenario
    return Knowledge(params=sc.controller, path=sc.path.path, speed=sc.speed, Ts=case.Ts,
                     tau_max=case.tau_max)


def run_case(case: Case, make: Callable[[Knowledge], Tracker]) -> Run:
    """Run the controller ``make(knowledge(case))`` on ``case``."""
    tracker = make(knowledge(case))
    plant = Plant(case.scenario.robot)  # the true robot: here and nowhere else
    wall = time.perf_counter()
    rec, status, reason = _simulate(case, tracker, plant)
    data = {k: np.asarray(v[:rec["n"]]) for k, v in rec.items() if k != "n"}
    return Run(controller=tracker.name, case=case.name, status=status, reason=reason,
               data=data, stats=tracker.stats(), rate_hz=tracker.rate_hz,
               wall_s=time.perf_counter() - wall)


def _simulate(case: Case, tracker: Tracker, plant: Plant):
    sc = case.scenario
    path = sc.path.path
    geo = fast_geometry(path)
    project, curvature = geo.project, geo.curvature
    frame = PathFrame(path)
    Ts, sub = case.Ts, case.substeps
    dt = Ts / sub
    h2, h6 = dt / 2, dt / 6  # as runtime.sim.loop's sampled mode (bit-identical runs)
    n = int(round(case.t_final / Ts))
    rec = {k: np.full(n + 1, np.nan) for k in CHANNELS}
    rec["n"] = 0
    lim1, lim2 = case.tau_max
    tau = np.zeros(2)
    pk = plant.kernel("plant_world", bind={"tau": tau})
    xm, xdm, prun = memoryview(pk["x"]), memoryview(pk["xdot"]), pk.run

    def f(x0, x1, x2, x3, x4, x5):
        xm[0], xm[1], xm[2], xm[3], xm[4], xm[5] = x0, x1, x2, x3, x4, x5
        prun()
        return tuple(xdm)

    init = sc.initial
    s0, d0, th0, beta0 = init.q
    x0, x1, x2 = (float(a) for a in world_pose(path, s0, d0, th0))
    x3, (x4, x5) = beta0, init.v
    s_guess = s0
    rng = np.random.default_rng(case.seed)
    sigma = None if case.noise_sigma is None else np.asarray(case.noise_sigma)
    s_end = path.length - 0.01 if (math.isfinite(path.length) and not path.closed) else math.inf
    m = Measurement()
    speed = sc.speed
    perf = time.perf_counter_ns
    status, reason = COMPLETED, ""
    try:
        for j in range(n + 1):
            t = j * Ts
            try:
                s, d, th = project(x0, x1, x2, s_guess)
            except paths.PathProjectionError as exc:
                raise _Stop(LEFT_DOMAIN, f"t = {t:.4g} s: {exc}") from None
            except NonFinitePose as exc:
                raise _Stop(NONFINITE, f"t = {t:.4g} s: {exc}") from None
            s_guess = s
            if not abs(th) < HALF_PI:
                raise _Stop(LEFT_DOMAIN, f"t = {t:.4g} s: |theta| = {abs(th):.4g} reached pi/2")
            if not abs(x3) < HALF_PI:
                raise _Stop(LEFT_DOMAIN, f"t = {t:.4g} s: |beta| = {abs(x3):.4g} reached pi/2")
            m.t = t
            m.v_ref, m.v_ref_dot = speed(t)
            if sigma is None:
                m.s, m.d, m.theta, m.beta, m.v1, m.v2 = s, d, th, x3, x4, x5
                m.x, m.y, m.psi = x0, x1, x2
            else:
                e = rng.standard_normal(6) * sigma
                m.s, m.d, m.theta = s + e[0], d + e[1], th + e[2]
                m.beta, m.v1, m.v2 = x3 + e[3], x4 + e[4], x5 + e[5]
                m.x, m.y, m.psi = frame.pose(m.s, m.d, m.theta)
            m.curv = curvature(m.s)
            if j == 0:
                tracker.reset(m)
            c0 = perf()
            try:
                t1, t2 = tracker.step(m)
            except Exception as exc:  # a refusal or a failure, never silent
                kind = REFUSED if type(exc).__module__.startswith("runtime.control") else FAILED
                raise _Stop(kind, f"t = {t:.4g} s: {type(exc).__name__}: {exc}") from None
            c1 = perf()
            if not (math.isfinite(t1) and math.isfinite(t2)):
                raise _Stop(NONFINITE, f"t = {t:.4g} s: torques {t1!r}, {t2!r}")
            a1, a2 = min(max(t1, -lim1), lim1), min(max(t2, -lim2), lim2)
            tau[0], tau[1] = a1, a2
            i = rec["n"]
            vs, bs = tracker.setpoints()
            for k, val in (("t", t), ("s", s), ("d", d), ("theta", th), ("beta", x3),
                           ("v1", x4), ("v2", x5), ("x", x0), ("y", x1), ("psi", x2),
                           ("curv", curvature(s)[0]), ("v_ref", m.v_ref), ("tau1", a1),
                           ("tau2", a2), ("tau1_demand", t1), ("tau2_demand", t2),
                           ("v_set", vs), ("beta_set", bs), ("step_ns", c1 - c0),
                           ("updated", 1.0 if tracker.updated else 0.0)):
                rec[k][i] = val
            rec["n"] = i + 1
            if j == n:
                break
            if s > s_end:
                raise _Stop(END_OF_PATH, f"reached the end of the path (s = {s:.5g} m)")
            for _ in range(sub):
                a = f(x0, x1, x2, x3, x4, x5)
                b = f(x0 + h2 * a[0], x1 + h2 * a[1], x2 + h2 * a[2], x3 + h2 * a[3],
                      x4 + h2 * a[4], x5 + h2 * a[5])
                c = f(x0 + h2 * b[0], x1 + h2 * b[1], x2 + h2 * b[2], x3 + h2 * b[3],
                      x4 + h2 * b[4], x5 + h2 * b[5])
                e_ = f(x0 + dt * c[0], x1 + dt * c[1], x2 + dt * c[2], x3 + dt * c[3],
                       x4 + dt * c[4], x5 + dt * c[5])
                x0 += h6 * (a[0] + 2 * (b[0] + c[0]) + e_[0])
                x1 += h6 * (a[1] + 2 * (b[1] + c[1]) + e_[1])
                x2 += h6 * (a[2] + 2 * (b[2] + c[2]) + e_[2])
                x3 += h6 * (a[3] + 2 * (b[3] + c[3]) + e_[3])
                x4 += h6 * (a[4] + 2 * (b[4] + c[4]) + e_[4])
                x5 += h6 * (a[5] + 2 * (b[5] + c[5]) + e_[5])
    except _Stop as stop:
        status, reason = stop.status, stop.reason
    return rec, status, reason
