"""The closed loop of the comparison: the true robot, the sensors, any :class:`Tracker`.

The one place that holds the true robot (:class:`runtime.sim.plant.RobotParams`):
the controller is built from a :class:`~.knowledge.Knowledge` and sees only
:class:`~.knowledge.Measurement`.

Every ``Ts`` (1 kHz): the true pose is projected on the path (the localisation),
the measurement is formed (plus Gaussian noise on ``(s, d, theta, beta, v1, v2)``
if the case asks for it, the same draws for every controller), the controller is
called and timed (wall time and thread CPU time around the whole call), its
torques are limited to the actuator's ``tau_max`` and held (zero-order hold)
while the world-frame plant is integrated by RK4 in ``case.substeps`` steps
(:mod:`.plantstep`, one compiled call per period).  What the plant may do that no
controller models: a load shift (``case.robot_change``: the robot's parameters
change between two samples) and a first-order steering actuator
(``case.steer_lag``: the applied steering torque lags the demanded one).  The run
stops, with a status and a reason, when the true state leaves the paper's domain
(``|d| >= R`` where the projection ends, ``|theta|`` or ``|beta| >= pi/2``), when
the controller refuses or fails, or at the end of an open path.  Every sample is
recorded.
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
from runtime.studies.compare.cases import Case
from runtime.studies.compare.knowledge import Knowledge, Measurement
from runtime.studies.compare.pathframe import PathFrame
from runtime.studies.compare.plantstep import step_kernel
from runtime.studies.compare.tracker import Tracker

HALF_PI = 0.5 * math.pi
#: Recorded channels, one value per sample.  ``tau2_applied`` is the steering torque
#: the actuator applies at the sample (the limited demand unless the case has a lag).
CHANNELS = ("t", "s", "d", "theta", "beta", "v1", "v2", "x", "y", "psi", "curv", "v_ref",
            "tau1", "tau2", "tau1_demand", "tau2_demand", "tau2_applied", "v_set",
            "beta_set", "step_ns", "cpu_ns", "updated")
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


def run_case(case: Case, make: Callable[[Knowledge], Tracker], name: str | None = None,
             cpu_time: bool = True) -> Run:
    """Run the controller ``make(knowledge(case))`` on ``case`` (``name``: its table name,
    default the tracker's own).  ``cpu_time=False`` skips the thread-CPU timer around the
    calls (``cpu_ns`` is NaN): it is a system call, and on a loaded machine each one can
    hand the core to another process, so runs that report no compute (the far starts, the
    tuning) leave it out."""
    tracker = make(knowledge(case))
    wall = time.perf_counter()
    rec, status, reason = _simulate(case, tracker, cpu_time)
    data = {k: np.asarray(v[:rec["n"]]) for k, v in rec.items() if k != "n"}
    return Run(controller=name or tracker.name, case=case.name, status=status, reason=reason,
               data=data, stats=tracker.stats(), rate_hz=tracker.rate_hz,
               wall_s=time.perf_counter() - wall)


def _nan_ns() -> float:
    return math.nan


def _simulate(case: Case, tracker: Tracker, cpu_time: bool = True):
    sc = case.scenario
    path = sc.path.path
    geo = fast_geometry(path)
    project, curvature = geo.project, geo.curvature
    frame = PathFrame(path)
    Ts = case.Ts
    n = int(round(case.t_final / Ts))
    rec = {k: np.full(n + 1, np.nan) for k in CHANNELS}
    rec["n"] = 0
    lim1, lim2 = case.tau_max
    # the true robot: here and nowhere else (the plant step takes its parameters as input)
    pk = step_kernel(case.substeps)
    pk["theta_plant"][:] = sc.robot.as_vector()
    pk["h"][0] = Ts / case.substeps
    pk["lag"][0] = 0.0 if case.steer_lag is None else 1.0 / case.steer_lag
    change = case.robot_change
    j_change = None if change is None else int(round(change[0] / Ts))
    xin, tin, ain = (memoryview(pk[k]) for k in ("x", "tau", "a2"))
    xout, aout, prun = memoryview(pk["x_next"]), memoryview(pk["a2_next"]), pk.run

    init = sc.initial
    s0, d0, th0, beta0 = init.q
    x0, x1, x2 = (float(a) for a in world_pose(path, s0, d0, th0))
    x3, (x4, x5) = beta0, init.v
    a2 = 0.0
    s_guess = s0
    rng = np.random.default_rng(case.seed)
    sigma = None if case.noise_sigma is None else np.asarray(case.noise_sigma)
    s_end = path.length - 0.01 if (math.isfinite(path.length) and not path.closed) else math.inf
    m = Measurement()
    speed = sc.speed
    perf, cpu = time.perf_counter_ns, (time.thread_time_ns if cpu_time else _nan_ns)
    status, reason = COMPLETED, ""
    try:
        for j in range(n + 1):
            t = j * Ts
            if j == j_change:
                pk["theta_plant"][:] = change[1].as_vector()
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
            c0, w0 = cpu(), perf()
            try:
                t1, t2 = tracker.step(m)
            except Exception as exc:  # a refusal or a failure, never silent
                kind = REFUSED if type(exc).__module__.startswith("runtime.control") else FAILED
                raise _Stop(kind, f"t = {t:.4g} s: {type(exc).__name__}: {exc}") from None
            w1, c1 = perf(), cpu()
            if not (math.isfinite(t1) and math.isfinite(t2)):
                raise _Stop(NONFINITE, f"t = {t:.4g} s: torques {t1!r}, {t2!r}")
            a1, b2 = min(max(t1, -lim1), lim1), min(max(t2, -lim2), lim2)
            i = rec["n"]
            vs, bs = tracker.setpoints()
            for k, val in (("t", t), ("s", s), ("d", d), ("theta", th), ("beta", x3),
                           ("v1", x4), ("v2", x5), ("x", x0), ("y", x1), ("psi", x2),
                           ("curv", curvature(s)[0]), ("v_ref", m.v_ref), ("tau1", a1),
                           ("tau2", b2), ("tau1_demand", t1), ("tau2_demand", t2),
                           ("tau2_applied", b2 if case.steer_lag is None else a2),
                           ("v_set", vs), ("beta_set", bs), ("step_ns", w1 - w0),
                           ("cpu_ns", c1 - c0), ("updated", 1.0 if tracker.updated else 0.0)):
                rec[k][i] = val
            rec["n"] = i + 1
            if j == n:
                break
            if s > s_end:
                raise _Stop(END_OF_PATH, f"reached the end of the path (s = {s:.5g} m)")
            xin[0], xin[1], xin[2], xin[3], xin[4], xin[5] = x0, x1, x2, x3, x4, x5
            tin[0], tin[1], ain[0] = a1, b2, a2
            prun()
            x0, x1, x2, x3, x4, x5 = xout
            a2 = aout[0]
    except _Stop as stop:
        status, reason = stop.status, stop.reason
    return rec, status, reason
