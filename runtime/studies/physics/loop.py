"""The closed loop on MuJoCo: the car's sensors, any controller, the actuator limit, the engine.

The firmware's view, every ``Ts`` (1 kHz):

1. read the sensors (:meth:`runtime.sim.mujoco_car.MujocoCar.sensors`): the pose of P
   projected on the path (``runtime.sim.geometry``'s fast projection, warm-started
   at the previous ``s``) gives ``s, d, theta``; the steering joint ``beta`` and
   ``v2``; the rear wheels' odometry ``v1``; plus the comparison's held Gaussian
   noise on all six if the case asks for it (the same draws for every controller);
2. call the controller (a :class:`~runtime.studies.compare.tracker.Tracker`, timed);
3. clip its torques to the actuator limit (and the drive's to what its motor gives
   at the wheel's speed, :meth:`~runtime.sim.mujoco_car.MujocoCar.drive_available`)
   and hold them while MuJoCo takes ``Ts / timestep`` physics steps (one
   ``mj_step`` call).

The true state is recorded beside the measurement: the lateral slip of P, the front
tyre's slip, the chassis' tilt, the steering stop.  A run stops, with a status and
a reason, when the true pose has no path coordinates (``|d| >= R``), ``|theta|`` or
``|beta|`` reaches pi/2, the chassis tilts past 45 degrees (rolled over), the state
is not finite, or the controller refuses or fails.  The true robot lives in the
:class:`~runtime.sim.mujoco_car.MujocoCar` built here and nowhere else.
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
from runtime.sim.mujoco_car import CarOptions, MujocoCar
from runtime.sim.mujoco_car._model import ROLLOVER_TILT
from runtime.sim.scenario import Scenario
from runtime.studies.compare.knowledge import Knowledge, Measurement
from runtime.studies.compare.pathframe import PathFrame
from runtime.studies.compare.tracker import Tracker

HALF_PI = 0.5 * math.pi
#: Recorded channels, one value per sample (``v1`` measured, ``v_long``/``v_lat`` true).
CHANNELS = ("t", "s", "d", "theta", "beta", "v1", "v2", "x", "y", "psi", "curv", "v_ref",
            "v_long", "v_lat", "front_slip", "tilt", "tau1", "tau2", "tau1_demand",
            "tau2_demand", "steer_stop", "step_ns")
#: Statuses; only the first counts as a completed run.
COMPLETED, LEFT_DOMAIN, ROLLED_OVER = "completed", "left_domain", "rolled_over"
REFUSED, FAILED, NONFINITE = "refused", "failed", "nonfinite"


@dataclasses.dataclass(frozen=True)
class PhysicsCase:
    """One run's setting: the scenario, the car, the sensors and the actuator limit.

    ``scenario`` gives the path, the speed reference, the initial state, the true
    robot (used only to build the car) and the controller parameters (the knowledge
    every controller gets); its integration and uncertainty sections are not used.
    """

    name: str
    scenario: Scenario
    car: CarOptions
    t_final: float = 20.0
    Ts: float = 1e-3
    tau_max: tuple[float, float] = (math.inf, math.inf)
    noise_sigma: tuple[float, ...] | None = None
    seed: int = 0
    t_late: float = 10.0

    def __post_init__(self) -> None:
        sub = self.Ts / self.car.timestep
        if not (sub >= 1 and abs(sub - round(sub)) < 1e-9):
            raise ValueError(f"car.timestep={self.car.timestep!r}: the control period "
                             f"Ts={self.Ts!r} must be a whole number of physics steps")
        if not (math.isfinite(self.t_final) and self.t_final > 0):
            raise ValueError(f"t_final={self.t_final!r}: must be finite and > 0")
        if self.noise_sigma is not None and len(self.noise_sigma) != 6:
            raise ValueError(f"noise_sigma={self.noise_sigma!r}: six standard deviations "
                             "(s, d, theta, beta, v1, v2) or None")

    @property
    def substeps(self) -> int:
        return round(self.Ts / self.car.timestep)


@dataclasses.dataclass
class PhysicsRun:
    """One controller on one case: the recorded samples, how it ended, its cost."""

    controller: str
    case: str
    status: str
    reason: str
    data: dict[str, np.ndarray]
    stats: dict
    cpu_s: float
    wall_s: float
    #: MuJoCo's full ``qpos`` every ``qpos_every`` samples (for rendering), if asked for.
    qpos: np.ndarray | None = None

    @property
    def completed(self) -> bool:
        return self.status == COMPLETED

    @property
    def t_end(self) -> float:
        t = self.data["t"]
        return float(t[-1]) if len(t) else 0.0

    @property
    def realtime_factor(self) -> float:
        """Simulated time over the CPU time of this process's loop (one core)."""
        return self.t_end / self.cpu_s if self.cpu_s > 0 else math.nan


class _Stop(Exception):
    def __init__(self, status: str, reason: str):
        super().__init__(reason)
        self.status, self.reason = status, reason


def knowledge(case: PhysicsCase) -> Knowledge:
    """What the controllers of ``case`` are told (no true robot in it)."""
    sc = case.scenario
    return Knowledge(params=sc.controller, path=sc.path.path, speed=sc.speed, Ts=case.Ts,
                     tau_max=case.tau_max)


def run_mujoco(case: PhysicsCase, make: Callable[[Knowledge], Tracker],
               car: MujocoCar | None = None, qpos_every: int = 0) -> PhysicsRun:
    """Run the controller ``make(knowledge(case))`` on the MuJoCo car of ``case``.

    ``car``: an already built car of the same robot and options (reused between
    runs; it is placed afresh).  ``qpos_every``: also keep MuJoCo's ``qpos`` every
    that many samples (0: not).
    """
    tracker = make(knowledge(case))
    sc = case.scenario
    if car is None:
        car = MujocoCar(sc.robot, case.car)  # the true robot: here and nowhere else
    elif car.options != case.car or car.robot != sc.robot:
        raise ValueError("car: built for another robot or other options than the case's")
    path = sc.path.path
    s0, d0, th0, beta0 = sc.initial.q
    x0, y0, psi0 = (float(a) for a in world_pose(path, s0, d0, th0))
    car.place(x0, y0, psi0, beta0)
    wall, cpu = time.perf_counter(), time.process_time()
    snaps: list | None = [] if qpos_every > 0 else None
    rows, status, reason = _simulate(case, tracker, car, snaps, qpos_every)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    arr = np.array(rows, dtype=float).reshape(-1, len(CHANNELS))
    data = {k: arr[:, i].copy() for i, k in enumerate(CHANNELS)}
    return PhysicsRun(controller=tracker.name, case=case.name, status=status, reason=reason,
                      data=data, stats=tracker.stats(), cpu_s=cpu, wall_s=wall,
                      qpos=None if snaps is None else np.array(snaps))


def _simulate(case: PhysicsCase, tracker: Tracker, car: MujocoCar, snaps: list | None,
              every: int):
    sc = case.scenario
    path = sc.path.path
    geo = fast_geometry(path)
    project, curvature = geo.project, geo.curvature
    frame = PathFrame(path)
    Ts, sub = case.Ts, case.substeps
    n = int(round(case.t_final / Ts))
    lim1, lim2 = case.tau_max
    rng = np.random.default_rng(case.seed)
    sigma = None if case.noise_sigma is None else np.asarray(case.noise_sigma)
    s_guess = sc.initial.q[0]
    speed = sc.speed
    read, stop_engaged, step, drive = car.read, car.steer_limited, car.step, car.drive_available
    m = Measurement()
    perf = time.perf_counter_ns
    rows: list[tuple] = []
    status, reason = COMPLETED, ""
    try:
        for j in range(n + 1):
            t = j * Ts
            x, y, psi, beta, v1, v2, v_long, v_lat, tilt, slip = read()
            try:
                s, d, th = project(x, y, psi, s_guess)
            except paths.PathProjectionError as exc:
                raise _Stop(LEFT_DOMAIN, f"t = {t:.4g} s: {exc}") from None
            except NonFinitePose as exc:
                raise _Stop(NONFINITE, f"t = {t:.4g} s: {exc}") from None
            s_guess = s
            if not abs(th) < HALF_PI:
                raise _Stop(LEFT_DOMAIN, f"t = {t:.4g} s: |theta| = {abs(th):.4g} reached pi/2")
            if not abs(beta) < HALF_PI:
                raise _Stop(LEFT_DOMAIN, f"t = {t:.4g} s: |beta| = {abs(beta):.4g} reached pi/2")
            if tilt > ROLLOVER_TILT:
                raise _Stop(ROLLED_OVER, f"t = {t:.4g} s: the chassis tilted "
                            f"{math.degrees(tilt):.0f} degrees")
            m.t = t
            m.v_ref, m.v_ref_dot = speed(t)
            if sigma is None:
                m.s, m.d, m.theta, m.beta, m.v1, m.v2 = s, d, th, beta, v1, v2
                m.x, m.y, m.psi = x, y, psi
            else:
                e = rng.standard_normal(6) * sigma
                m.s, m.d, m.theta = s + e[0], d + e[1], th + e[2]
                m.beta, m.v1, m.v2 = beta + e[3], v1 + e[4], v2 + e[5]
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
            a1 = drive(lim1 if t1 > lim1 else (-lim1 if t1 < -lim1 else t1), lim1)
            a2 = lim2 if t2 > lim2 else (-lim2 if t2 < -lim2 else t2)
            rows.append((t, s, d, th, beta, v1, v2, x, y, psi, curvature(s)[0], m.v_ref,
                         v_long, v_lat, slip, tilt, a1, a2, t1, t2,
                         1.0 if stop_engaged() else 0.0, c1 - c0))
            if snaps is not None and j % every == 0:
                snaps.append(car.data.qpos.copy())
            if j == n:
                break
            if not step(a1, a2, sub):
                raise _Stop(NONFINITE, f"t = {t + Ts:.4g} s: MuJoCo's state is not finite")
    except _Stop as stop:
        status, reason = stop.status, stop.reason
    return rows, status, reason
