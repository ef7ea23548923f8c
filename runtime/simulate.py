"""Closed-loop simulation: the true robot under the controller, fixed-step RK4.

World frame (the reference, :data:`Frame.WORLD`): state ``(x, y, psi, beta, v1,
v2, bhat, chat)``.  At every controller evaluation the pose is projected on the
path (warm-started at the previous step's ``s``) to measure ``(s, d, theta)``,
as a real robot would, and the curvature and its derivatives are sampled at
``s``.  Path frame (:data:`Frame.PATH`, the cross-check): model (1) integrated
directly in ``(s, d, theta, beta, v1, v2)``.

Modes:

* continuous -- the controller at every RK4 stage (``Ts = 0``); the estimates
  are RK4 states driven by ``est_dot`` and clamped onto ``[1/l_max, 1/l_min] x
  [1/r_max, 1/r_min]`` after each step.  The estimates fed to the controller at
  the intermediate stages are clamped too: the update laws (10), (14) only cut
  the drive *at* a bound, so a stage state can overshoot it by O(dt), and the
  guarded law refuses estimates outside the intervals.
* sampled -- the controller every ``Ts`` with ``Ts`` as input: torques held
  (zero-order hold), estimates advanced by the controller's ``est_next``; the
  plant integrated by RK4 with the finer step ``dt``.

The loop is Python driving compiled code: the controller's guarded kernel
(:meth:`runtime.controller.Controller.kernel`) and the plant's
(:class:`runtime.plant.Plant`), bound once to preallocated arrays that are
read and written through memoryviews (Python floats, no allocation per call).
The plant reads the torques directly from the controller's output array.

A run stops, never continues silently, when the controller refuses the state
(``DomainError``), the law overflows, or the pose has no path coordinates; the
result records the status and the reason.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import tqdm

from runtime import paths
from runtime.control import artifacts, errors
from runtime.control.controller import Backend, Controller
from runtime.geometry import NonFinitePose, fast_geometry
from runtime.plant import Plant
from runtime.result import BASE_CHANNELS, RunStatus, SimResult
from runtime.scenario import Frame, Mode, Scenario

#: Signature of a user disturbance: generalized forces from (t, beta, v1, v2).
Disturbance = Callable[[float, float, float, float], tuple[float, float]]

#: Negative real-axis stability limit of classical RK4 (|lambda| dt < 2.785).
RK4_STABILITY = 2.785
#: An open path ends this far [m] before its last point (the closest point must
#: stay strictly inside the path for the projection to be defined).
END_MARGIN = 0.01

_DIAG = artifacts.layout().output("diag").entries
CHANNELS = BASE_CHANNELS + _DIAG


class _Stop(Exception):
    def __init__(self, status: RunStatus, reason: str):
        super().__init__(reason)
        self.status, self.reason = status, reason


# --- helpers -------------------------------------------------------------------------


def world_pose(path: paths.Path, s, d, theta):
    """World pose ``(x, y, psi)`` of path coordinates: ``P = Q(s) + d N(s)``,
    ``psi = heading(s) + theta`` (arrays or scalars)."""
    qx, qy = path.position(s)
    nx, ny = path.normal(s)
    return (np.asarray(qx + d * nx, dtype=float), np.asarray(qy + d * ny, dtype=float),
            np.asarray(path.heading(s) + theta, dtype=float))


def uncertainty(scenario: Scenario, extra: Disturbance | None = None) -> Disturbance | None:
    """The scenario's disturbance + friction (+ ``extra``) as one function, or None."""
    parts = []
    if scenario.disturbance is not None:
        dist = scenario.disturbance
        parts.append(lambda t, beta, v1, v2: dist(t))
    if scenario.friction is not None:
        fr = scenario.friction
        parts.append(lambda t, beta, v1, v2: fr(v1, v2))
    if extra is not None:
        parts.append(extra)
    if not parts:
        return None
    if len(parts) == 1:
        return parts[0]
    if len(parts) == 2:
        first, second = parts

        def both(t, beta, v1, v2):
            a, b = first(t, beta, v1, v2)
            c, d = second(t, beta, v1, v2)
            return a + c, b + d

        return both

    def total(t, beta, v1, v2):
        f1 = f2 = 0.0
        for p in parts:
            a, b = p(t, beta, v1, v2)
            f1 += a
            f2 += b
        return f1, f2

    return total


# --- the loops -----------------------------------------------------------------------


class _Recorder:
    """Preallocated rows of all channels; a row per recorded sample."""

    def __init__(self, n_rows: int):
        self.data = np.full((n_rows, len(CHANNELS)), np.nan)
        self.t = np.full(n_rows, np.nan)
        self.n = 0
        self._base = len(BASE_CHANNELS)

    def add(self, t: float, base: tuple, diag: np.ndarray) -> None:
        i = self.n
        self.t[i] = t
        self.data[i, :self._base] = base
        self.data[i, self._base:] = diag
        self.n = i + 1

    def channels(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        rows = self.data[:self.n]
        return self.t[:self.n].copy(), {name: rows[:, j].copy()
                                        for j, name in enumerate(CHANNELS)}


def simulate(scenario: Scenario, *, progress: bool = False, disturbance: Disturbance | None = None,
             controller: Controller | None = None, plant: Plant | None = None,
             backend: Backend = Backend.AUTO, cache_dir=None) -> SimResult:
    """Run a scenario and return its :class:`~runtime.result.SimResult`.

    Parameters
    ----------
    scenario : Scenario
        What to run (path, speed, initial state, robot, controller, integration).
    progress : bool
        Show a tqdm progress bar.
    disturbance : callable, optional
        Extra generalized forces ``f(t, beta, v1, v2) -> (f1, f2)`` added to the
        scenario's disturbance and friction (only the steering angle and the
        velocities: they are the same in both frames).
    controller, plant : optional
        Prebuilt objects (default: built from the scenario).  The controller sees
        only ``scenario.controller``; the plant only ``scenario.robot``.
    backend : Backend
        For the objects built here (``AUTO``: compiled, else CasADi with a warning).
    cache_dir : path, optional
        Build cache.

    Returns
    -------
    SimResult
        Never raises for a state that leaves the domain: the run stops and
        ``result.status`` / ``result.reason`` say why.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario={scenario!r}: must be a Scenario")
    if controller is None:
        controller = Controller(scenario.controller, scenario.h, backend=backend,
                                cache_dir=cache_dir)
    elif controller.params != scenario.controller or controller.h != scenario.h:
        raise ValueError("controller: its params/h differ from the scenario's")
    if plant is None:
        plant = Plant(scenario.robot, backend=backend, cache_dir=cache_dir)
    elif plant.robot != scenario.robot:
        raise ValueError("plant: its robot differs from the scenario's")
    loop = _Loop(scenario, controller, plant, uncertainty(scenario, disturbance))
    return loop.run(progress)


class _Loop:
    """Kernels, memoryviews and closures of one run."""

    def __init__(self, sc: Scenario, controller: Controller, plant: Plant,
                 gen: Disturbance | None):
        self.sc, self.controller, self.plant, self.gen = sc, controller, plant, gen
        self.path = sc.path.path
        self.kernel = controller.kernel()
        world = sc.integration.frame is Frame.WORLD
        self.pk = plant.kernel("plant_world" if world else "plant_path",
                               bind={"tau": self.kernel.tau})
        (self.bl, self.bu), (self.cl, self.cu) = sc.controller.estimate_bounds
        self.geometry = fast_geometry(self.path)
        self.project = self.geometry.project
        self.const_curv = self.geometry.constant
        self.ext = {"tau1": [math.inf, -math.inf], "tau2": [math.inf, -math.inf],
                    "bhat": [math.inf, -math.inf], "chat": [math.inf, -math.inf]}
        L = self.path.length
        self.s_end = L - END_MARGIN if (math.isfinite(L) and not self.path.closed) else math.inf

    # -- shared pieces ------------------------------------------------------------

    def _initial(self) -> tuple[list[float], float]:
        """World or path state vector (8) and the initial ``s`` (warm start)."""
        sc, init = self.sc, self.sc.initial
        if init.q is not None:
            s, d, th, beta = init.q
            x, y, psi = (float(a) for a in world_pose(self.path, s, d, th))
        else:
            x, y, psi = init.pose
            beta = init.beta
            s, d, th = self.project(x, y, psi, None)
        v1, v2 = init.v
        if sc.integration.frame is Frame.WORLD:
            return [x, y, psi, beta, v1, v2, sc.bhat0, sc.chat0], s
        return [s, d, th, beta, v1, v2, sc.bhat0, sc.chat0], s

    def _error(self) -> _Stop:
        err = self.kernel.error()
        status = (RunStatus.NONFINITE if isinstance(err, errors.NonFiniteOutputError)
                  else RunStatus.DOMAIN_ERROR)
        return _Stop(status, f"{type(err).__name__}: {err}")

    # -- run ----------------------------------------------------------------------

    def run(self, progress: bool) -> SimResult:
        sc = self.sc
        integ = sc.integration
        n_steps = integ.steps
        every = integ.record_every
        rec = _Recorder(n_steps // every + 2)
        bar = tqdm.tqdm(total=n_steps, unit="step", unit_scale=True, disable=not progress,
                        mininterval=0.5, desc=sc.name, leave=False)
        status, reason = RunStatus.COMPLETED, ""
        t0 = time.perf_counter()
        self._done = 0
        loop = self._continuous if integ.mode is Mode.CONTINUOUS else self._sampled
        try:
            for _ in loop(rec, bar):  # the generator yields at each recorded sample
                pass
        except _Stop as stop:
            status, reason = stop.status, stop.reason
        except paths.PathProjectionError as exc:
            status, reason = RunStatus.PROJECTION_ERROR, f"PathProjectionError: {exc}"
        except NonFinitePose as exc:
            status, reason = RunStatus.NONFINITE, f"the state is not finite: {exc}"
        except KeyboardInterrupt:
            status, reason = RunStatus.INTERRUPTED, "KeyboardInterrupt"
        finally:
            bar.close()
        wall = time.perf_counter() - t0
        done = self._done
        t, channels = rec.channels()
        if integ.frame is Frame.PATH and len(t):
            x, y, psi = world_pose(self.path, channels["s"], channels["d"], channels["theta"])
            channels["x"], channels["y"], channels["psi"] = x, y, psi
        meta = {
            "scenario": sc.to_dict(),
            "dt": integ.dt, "Ts": integ.Ts, "mode": integ.mode.value,
            "frame": integ.frame.value, "steps": done, "t_end": done * integ.dt,
            "wall_time_s": wall, "steps_per_s": done / wall if wall > 0 else math.nan,
            "controller_backend": self.controller.backend.value,
            "plant_backend": self.plant.backend.value,
            "estimate_bounds": [list(b) for b in sc.controller.estimate_bounds],
            "extrema": {k: v for k, v in self.ext.items() if v[0] <= v[1]},
            "generated": artifacts.layout().stamp,
        }
        result = SimResult(t, channels, status, reason, meta)
        meta["stiffness"] = stiffness(result, sc)
        return result

    # -- continuous: controller at every RK4 stage ----------------------------------

    def _continuous(self, rec: _Recorder, bar):
        sc, k = self.sc, self.kernel
        integ = sc.integration
        dt, h2, h6 = integ.dt, integ.dt / 2, integ.dt / 6
        n_steps, every = integ.steps, integ.record_every
        world = integ.frame is Frame.WORLD
        bl, bu, cl, cu = self.bl, self.bu, self.cl, self.cu
        qm, vm, em, rm, pm = (memoryview(a) for a in (k.q, k.v, k.est, k.ref, k.path))
        taum, edm, diag = memoryview(k.tau), memoryview(k.est_dot), k.diag
        ctrl = k.__call__  # run + status
        pk = self.pk
        prun = pk.run
        dm = memoryview(pk["tau_dist"])
        speed, gen, project = sc.speed, self.gen, self.project
        const_curv = self.const_curv
        curvature = self.geometry.curvature
        if const_curv is not None:
            pm[0], pm[1], pm[2], pm[3] = const_curv
        if speed.is_constant:
            rm[0], rm[1] = speed(0.0)
        const_speed = speed.is_constant
        error = self._error
        if world:
            xm, xdm = memoryview(pk["x"]), memoryview(pk["xdot"])
        else:
            qpm, vpm, cpm = memoryview(pk["q"]), memoryview(pk["v"]), memoryview(pk["curv"])
            qdm, vdm = memoryview(pk["qdot"]), memoryview(pk["vdot"])
        X, s_guess = self._initial()
        ext = self.ext
        e_t1, e_t2, e_b, e_c = ext["tau1"], ext["tau2"], ext["bhat"], ext["chat"]
        e_b[:] = [X[6], X[6]]
        e_c[:] = [X[7], X[7]]
        s_end = self.s_end

        def f_world(t, x, y, psi, beta, v1, v2, bh, ch):
            s, d, th = project(x, y, psi, s_guess)
            qm[0] = s
            qm[1] = d
            qm[2] = th
            qm[3] = beta
            vm[0] = v1
            vm[1] = v2
            em[0] = bl if bh < bl else (bu if bh > bu else bh)
            em[1] = cl if ch < cl else (cu if ch > cu else ch)
            if const_curv is None:
                pm[0], pm[1], pm[2], pm[3] = curvature(s)
            if not const_speed:
                rm[0], rm[1] = speed(t)
            if ctrl():
                raise error()
            if gen is not None:
                dm[0], dm[1] = gen(t, beta, v1, v2)
            xm[0] = x
            xm[1] = y
            xm[2] = psi
            xm[3] = beta
            xm[4] = v1
            xm[5] = v2
            prun()
            a, b, c, d_, e, g = xdm
            return a, b, c, d_, e, g, edm[0], edm[1]

        def f_path(t, s, d, th, beta, v1, v2, bh, ch):
            qm[0] = qpm[0] = s
            qm[1] = qpm[1] = d
            qm[2] = qpm[2] = th
            qm[3] = qpm[3] = beta
            vm[0] = vpm[0] = v1
            vm[1] = vpm[1] = v2
            em[0] = bl if bh < bl else (bu if bh > bu else bh)
            em[1] = cl if ch < cl else (cu if ch > cu else ch)
            if const_curv is None:
                pm[0], pm[1], pm[2], pm[3] = curvature(s)
            cpm[0] = pm[0]
            if not const_speed:
                rm[0], rm[1] = speed(t)
            if ctrl():
                raise error()
            if gen is not None:
                dm[0], dm[1] = gen(t, beta, v1, v2)
            prun()
            a, b, c, d_ = qdm
            return a, b, c, d_, vdm[0], vdm[1], edm[0], edm[1]

        f = f_world if world else f_path
        x0, x1, x2, x3, x4, x5, x6, x7 = X
        self._done = 0
        sum1 = sum2 = 0.0
        n_sum = 0
        for n in range(n_steps + 1):
            t = n * dt
            a0, a1, a2, a3, a4, a5, a6, a7 = f(t, x0, x1, x2, x3, x4, x5, x6, x7)
            tau1, tau2 = taum[0], taum[1]
            sum1 += tau1
            sum2 += tau2
            n_sum += 1
            if tau1 < e_t1[0]:
                e_t1[0] = tau1
            if tau1 > e_t1[1]:
                e_t1[1] = tau1
            if tau2 < e_t2[0]:
                e_t2[0] = tau2
            if tau2 > e_t2[1]:
                e_t2[1] = tau2
            if n % every == 0 or n == n_steps:
                s, d, th = qm[0], qm[1], qm[2]
                if world:
                    pose = (x0, x1, x2)
                else:
                    pose = (math.nan, math.nan, math.nan)
                rec.add(t, (*pose, x3, x4, x5, s, d, th, x6, x7, tau1, tau2, sum1 / n_sum,
                            sum2 / n_sum, a6, a7, rm[0], rm[1], pm[0], dm[0], dm[1]), diag)
                sum1 = sum2 = 0.0
                n_sum = 0
                bar.update(n - bar.n)
                yield n
            if n == n_steps:
                break
            try:
                b0, b1, b2, b3, b4, b5, b6, b7 = f(t + h2, x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2,
                                                   x3 + h2 * a3, x4 + h2 * a4, x5 + h2 * a5,
                                                   x6 + h2 * a6, x7 + h2 * a7)
                c0, c1, c2, c3, c4, c5, c6, c7 = f(t + h2, x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2,
                                                   x3 + h2 * b3, x4 + h2 * b4, x5 + h2 * b5,
                                                   x6 + h2 * b6, x7 + h2 * b7)
                d0, d1, d2, d3, d4, d5, d6, d7 = f(t + dt, x0 + dt * c0, x1 + dt * c1, x2 + dt * c2,
                                                   x3 + dt * c3, x4 + dt * c4, x5 + dt * c5,
                                                   x6 + dt * c6, x7 + dt * c7)
            except (_Stop, paths.PathProjectionError, NonFinitePose):
                if n % every:  # keep the last accepted state in the record
                    self._record_state(rec, t, (x0, x1, x2, x3, x4, x5, x6, x7), f, world)
                raise
            x0 += h6 * (a0 + 2 * (b0 + c0) + d0)
            x1 += h6 * (a1 + 2 * (b1 + c1) + d1)
            x2 += h6 * (a2 + 2 * (b2 + c2) + d2)
            x3 += h6 * (a3 + 2 * (b3 + c3) + d3)
            x4 += h6 * (a4 + 2 * (b4 + c4) + d4)
            x5 += h6 * (a5 + 2 * (b5 + c5) + d5)
            x6 += h6 * (a6 + 2 * (b6 + c6) + d6)
            x7 += h6 * (a7 + 2 * (b7 + c7) + d7)
            # Continuous projection of (10), (14): clamp onto the intervals.
            x6 = bl if x6 < bl else (bu if x6 > bu else x6)
            x7 = cl if x7 < cl else (cu if x7 > cu else x7)
            if x6 < e_b[0]:
                e_b[0] = x6
            if x6 > e_b[1]:
                e_b[1] = x6
            if x7 < e_c[0]:
                e_c[0] = x7
            if x7 > e_c[1]:
                e_c[1] = x7
            s_guess = qm[0]
            self._done = n + 1
            if s_guess > s_end:
                self._record_state(rec, t + dt, (x0, x1, x2, x3, x4, x5, x6, x7), f, world)
                raise _Stop(RunStatus.END_OF_PATH, f"reached the end of the path "
                            f"(s = {s_guess:.6g} m of {self.path.length:.6g} m)")

    def _record_state(self, rec, t, X, f, world) -> None:
        """Record the state ``X`` at ``t`` outside the sampling grid (one more evaluation):
        the end of an open path, or the last accepted state before a stop."""
        k = self.kernel
        try:
            f(t, *X)
        except (_Stop, paths.PathProjectionError, NonFinitePose):
            return  # the end state has no path coordinates: keep the last sample
        pose = X[:3] if world else (math.nan,) * 3
        rec.add(t, (*pose, X[3], X[4], X[5], k.q[0], k.q[1], k.q[2], X[6], X[7],
                    k.tau[0], k.tau[1], k.tau[0], k.tau[1], k.est_dot[0], k.est_dot[1],
                    k.ref[0], k.ref[1], k.path[0], *self.pk["tau_dist"]), k.diag)

    # -- sampled-data: controller every Ts, ZOH, finer plant steps --------------------

    def _sampled(self, rec: _Recorder, bar):
        sc, k = self.sc, self.kernel
        integ = sc.integration
        dt, h2, h6, Ts = integ.dt, integ.dt / 2, integ.dt / 6, integ.Ts
        sub = integ.substeps
        n_samples = max(1, round(integ.t_final / Ts))
        every = round(integ.record_interval / Ts)
        world = integ.frame is Frame.WORLD
        qm, vm, em, rm, pm = (memoryview(a) for a in (k.q, k.v, k.est, k.ref, k.path))
        taum, edm, enm, diag = (memoryview(k.tau), memoryview(k.est_dot),
                                memoryview(k.est_next), k.diag)
        k.Ts[0] = Ts
        ctrl = k.__call__
        pk = self.pk
        prun = pk.run
        dm = memoryview(pk["tau_dist"])
        speed, gen, project = sc.speed, self.gen, self.project
        const_curv = self.const_curv
        curvature = self.geometry.curvature
        if const_curv is not None:
            pm[0], pm[1], pm[2], pm[3] = const_curv
        error = self._error
        if world:
            xm, xdm = memoryview(pk["x"]), memoryview(pk["xdot"])
        else:
            qpm, vpm, cpm = memoryview(pk["q"]), memoryview(pk["v"]), memoryview(pk["curv"])
            qdm, vdm = memoryview(pk["qdot"]), memoryview(pk["vdot"])
        X, s_guess = self._initial()
        ext = self.ext
        s_end = self.s_end

        def plant_world(t, x, y, psi, beta, v1, v2):
            if gen is not None:
                dm[0], dm[1] = gen(t, beta, v1, v2)
            xm[0] = x
            xm[1] = y
            xm[2] = psi
            xm[3] = beta
            xm[4] = v1
            xm[5] = v2
            prun()
            return tuple(xdm)

        def plant_path(t, s, d, th, beta, v1, v2):
            if gen is not None:
                dm[0], dm[1] = gen(t, beta, v1, v2)
            qpm[0] = s
            qpm[1] = d
            qpm[2] = th
            qpm[3] = beta
            vpm[0] = v1
            vpm[1] = v2
            cpm[0] = curvature(s)[0] if const_curv is None else const_curv[0]
            prun()
            a, b, c, d_ = qdm
            return a, b, c, d_, vdm[0], vdm[1]

        g = plant_world if world else plant_path
        x0, x1, x2, x3, x4, x5, bh, ch = X
        self._done = 0
        for j in range(n_samples + 1):
            t = j * Ts
            if world:
                s, d, th = project(x0, x1, x2, s_guess)
            else:
                s, d, th = x0, x1, x2
            qm[0], qm[1], qm[2], qm[3] = s, d, th, x3
            vm[0], vm[1] = x4, x5
            em[0], em[1] = bh, ch
            if const_curv is None:
                pm[0], pm[1], pm[2], pm[3] = curvature(s)
            rm[0], rm[1] = speed(t)
            if ctrl():
                raise error()
            s_guess = s
            for name, value in (("tau1", taum[0]), ("tau2", taum[1]), ("bhat", bh),
                                ("chat", ch)):
                e = ext[name]
                e[0], e[1] = min(e[0], value), max(e[1], value)
            if j % every == 0 or j == n_samples:
                if gen is not None:
                    dm[0], dm[1] = gen(t, x3, x4, x5)
                pose = (x0, x1, x2) if world else (math.nan,) * 3
                rec.add(t, (*pose, x3, x4, x5, s, d, th, bh, ch, taum[0], taum[1], taum[0],
                            taum[1], edm[0], edm[1], rm[0], rm[1], pm[0], dm[0], dm[1]), diag)
                bar.update(j * sub - bar.n)
                yield j * sub
            if j == n_samples:
                break
            if s > s_end:
                raise _Stop(RunStatus.END_OF_PATH, f"reached the end of the path "
                            f"(s = {s:.6g} m of {self.path.length:.6g} m)")
            for m in range(sub):
                tm = t + m * dt
                a0, a1, a2, a3, a4, a5 = g(tm, x0, x1, x2, x3, x4, x5)
                b0, b1, b2, b3, b4, b5 = g(tm + h2, x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2,
                                           x3 + h2 * a3, x4 + h2 * a4, x5 + h2 * a5)
                c0, c1, c2, c3, c4, c5 = g(tm + h2, x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2,
                                           x3 + h2 * b3, x4 + h2 * b4, x5 + h2 * b5)
                d0, d1, d2, d3, d4, d5 = g(tm + dt, x0 + dt * c0, x1 + dt * c1, x2 + dt * c2,
                                           x3 + dt * c3, x4 + dt * c4, x5 + dt * c5)
                x0 += h6 * (a0 + 2 * (b0 + c0) + d0)
                x1 += h6 * (a1 + 2 * (b1 + c1) + d1)
                x2 += h6 * (a2 + 2 * (b2 + c2) + d2)
                x3 += h6 * (a3 + 2 * (b3 + c3) + d3)
                x4 += h6 * (a4 + 2 * (b4 + c4) + d4)
                x5 += h6 * (a5 + 2 * (b5 + c5) + d5)
            bh, ch = enm[0], enm[1]
            self._done = (j + 1) * sub


def stiffness(result: SimResult, sc: Scenario) -> dict[str, float]:
    """How stiff the robust term's boundary layer is, against the step in use.

    Inside ``|u_tilde| < delta2 / chi`` the term ``Delta = -chi^2 u_tilde /
    (chi |u_tilde| + delta2)`` acts as a gain ``chi^2 / delta2``; on the steering
    channel, whose inertia is about ``I_s``, that is a rate ``lambda ~ (kp22 +
    chi^2 / delta2) / I_s``.  RK4 needs ``lambda dt < 2.785``, a zero-order hold
    ``lambda Ts < 2``; beyond, the torques chatter (a numerical or sampling
    limit cycle, not the continuous closed loop).  Evaluated over the second half
    of the run, after the transient.
    """
    t = result.t
    if len(t) < 2 or "chi" not in result.channels:
        return {}
    late = t >= t[0] + (t[-1] - t[0]) / 2
    chi = float(np.nanmax(result["chi"][late]))
    c = sc.controller
    rate = (c.Kp[1][1] + chi**2 / c.delta2) / sc.robot.I_s
    integ = sc.integration
    out = {"chi_max_late": chi, "rate_estimate": rate}
    if integ.mode is Mode.SAMPLED:
        # The held torque does not feed back within a sample: only Ts matters.
        out.update(zoh_Ts_limit=2.0 / rate, Ts_times_rate=integ.Ts * rate,
                   resolved=bool(integ.Ts * rate < 2.0))
    else:
        out.update(rk4_dt_limit=RK4_STABILITY / rate, dt_times_rate=integ.dt * rate,
                   resolved=bool(integ.dt * rate < RK4_STABILITY))
    return out


def frame_agreement(world: SimResult, path: SimResult) -> dict[str, float]:
    """Largest absolute difference of each channel between a world-frame and a
    path-frame run of the same scenario, over their common samples."""
    n = min(len(world), len(path))
    if n == 0 or not np.allclose(world.t[:n], path.t[:n], rtol=0, atol=1e-9):
        raise ValueError("the two runs do not share their sample times")
    names = ("s", "d", "theta", "beta", "v1", "v2", "bhat", "chat", "x", "y", "psi",
             "tau1", "tau2")
    out = {name: float(np.max(np.abs(world[name][:n] - path[name][:n]))) for name in names}
    out["final"] = {name: float(abs(world[name][n - 1] - path[name][n - 1])) for name in names}
    return out
