"""One continuous-time run on the reference integrator, as a :class:`SimResult`.

1. The closed loop (:func:`~runtime.sim.engine._model.closed_loop`) is integrated
   over the output grid ``t_k = k * record_interval`` (plus ``t_final`` if it is
   not on the grid) by one solver call.
2. At every sample the guarded law (the compiled ``Controller.batch``) gives the
   torques, ``est_dot``, the diagnostics and the domain status.  The first sample
   outside the domain brackets the exit: the interval before it is re-integrated
   on finer grids (32 outputs per level, to a bracket of 1-32 ns) and the run
   ends at the last state inside, with the failing margin's name in the reason.
3. A solver failure is localised the same way (the output range bisected, then
   the failing interval refined) and ends the run with ``solver_failure`` and
   SUNDIALS' flag and message: never a result past it.
4. Torque extrema are refined below the grid (:mod:`._peaks`); ``tau_avg`` is the
   mean torque over each output interval (a quadrature of the solver).
"""

from __future__ import annotations

import hashlib
import json
import math
import threading
import time

import numpy as np

from runtime.control import artifacts
from runtime.control.controller import Controller
from runtime.sim import paths
from runtime.sim.engine._backends import make_integrators
from runtime.sim.engine._model import closed_loop
from runtime.sim.engine._peaks import refine_extrema
from runtime.sim.engine._solver import EngineBackend, Integrators, SolverFailure, Tolerances
from runtime.sim.loop._common import CHANNELS, END_MARGIN, world_pose
from runtime.sim.result import BASE_CHANNELS, RunStatus, SimResult, _jsonable
from runtime.sim.scenario import Frame, Scenario, Solver

_EST = artifacts.layout().input("est")
_SUB = 32  #: outputs per level when a domain exit or a failure is localised
_LOCATE_WIDTH = 1e-9  #: [s] localise down to brackets of 1-32 ns


class _Guard:
    """The guarded law at sampled states: (t, X) -> Controller.batch output and inputs."""

    def __init__(self, ints: Integrators, controller: Controller):
        self.ints, self.controller = ints, controller

    def __call__(self, t: np.ndarray, X: np.ndarray):
        q, v, est, ref, path, forces = self.ints.measure(t, X)
        # The cores of the machine from the main thread; one core inside a worker thread
        # (a study's pool already runs one simulation per core).
        threads = None if threading.current_thread() is threading.main_thread() else 1
        batch = self.controller.batch(q, v, est, ref, path, 0.0, threads=threads)
        return batch, (q, v, est, ref, path, forces)


_LOCAL = threading.local()
_CACHE_SIZE = 8


def _prepared(sc: Scenario, solver: Solver, tol: Tolerances, controller: Controller,
              backend: EngineBackend = EngineBackend.AUTO):
    """The closed loop, its integrators and the guard, built once per model and thread.

    The model is everything of the scenario but the horizon, the output grid and the
    initial state.  The compiled backend's library is built once per structure (and
    cached on disk); in the SX virtual machine building a model (the SX graph,
    CasADi's integrator and its Jacobian, the mapped output functions) costs ~50 ms.
    A repeated run costs only the integration.
    """
    cache = getattr(_LOCAL, "cache", None)
    if cache is None:
        cache = _LOCAL.cache = {}
    d = sc.to_dict()
    for key in ("name", "description", "initial"):
        d.pop(key, None)
    d["integration"] = {"frame": sc.integration.frame.value}
    path = sc.path.path
    if isinstance(path, paths.TabulatedPath):  # its dict names the class or file only
        d["path_table"] = [hashlib.sha256(path.curvature_table().tobytes()).hexdigest(),
                           path.spacing, path.closed]
    key = (json.dumps(_jsonable(d), sort_keys=True), solver.value, tol, backend)
    entry = cache.get(key)
    if entry is None:
        if len(cache) >= _CACHE_SIZE:
            cache.clear()
        loop = closed_loop(sc)
        entry = cache[key] = (loop, make_integrators(loop, solver, tol, backend), {})
    loop, ints, guards = entry
    ints.reset()
    guard = guards.get(id(controller))
    if guard is None or guard.controller is not controller:
        if len(guards) >= _CACHE_SIZE:
            guards.clear()
        guard = guards[id(controller)] = _Guard(ints, controller)
    return loop, ints, guard


def _initial_estimates(sc: Scenario) -> tuple[float, ...]:
    est = tuple(float(e) for e in sc.est0)
    if len(est) != _EST.size:
        raise artifacts.ManifestError(f"the controller has {_EST.size} estimates "
                                      f"({', '.join(_EST.entries)}); the scenario gives "
                                      f"{len(est)}: runtime and generated/ are out of step")
    return est


def _initial_state(sc: Scenario) -> np.ndarray:
    path, init = sc.path.path, sc.initial
    if init.q is not None:
        s, d, th, beta = init.q
        x, y, psi = (float(a) for a in world_pose(path, s, d, th))
    else:
        x, y, psi = init.pose
        beta = init.beta
        s, d, th = path.project(x, y, psi, None)
    # Only the estimates that move are integrated (_model.Structure.moving).
    lo, hi = sc.controller.estimate_box
    est = [e for e, a, b in zip(_initial_estimates(sc), lo, hi, strict=True) if a < b]
    if sc.integration.frame is Frame.WORLD:
        return np.array([x, y, psi, beta, *init.v, *est], dtype=float)
    return np.array([s, d, th, beta, *init.v, *est], dtype=float)


def _locate(ints: Integrators, guard: _Guard, x0: np.ndarray, t0: float, width: float,
            failure: SolverFailure | None):
    """Refine the interval ``(t0, t0 + width]`` that holds a domain exit or a failure.

    Returns the last state inside the domain that the solver reached (its time,
    state and ``int tau dt`` from ``t0``), the event: ``("domain", message)`` or
    ``("solver", SolverFailure)`` (None if no finer level reproduced it), and the
    width of the bracket after that state that holds the event.
    """
    event = ("solver", failure) if failure is not None else None
    x, t, q_acc = x0, t0, np.zeros(2)
    while width / _SUB >= _LOCATE_WIDTH:
        H = width / _SUB
        X, Q, fail = ints.advance(x, t, H, _SUB)
        k = X.shape[1]
        times = t + H * np.arange(1, k + 1)
        bad = None
        if k:
            batch, _ = guard(times, X)
            failed = np.flatnonzero(~batch.ok)
            if failed.size:
                bad = int(failed[0])
                event = ("domain", batch.message(bad))
        if bad is None and fail is None:
            break  # nothing happens at this resolution: keep the coarser bracket
        if bad is None:
            event, bad = ("solver", fail), k
        if bad > 0:
            x, t = X[:, bad - 1], float(times[bad - 1])
            q_acc = q_acc + Q[:, :bad].sum(axis=1)
        width = H
    return t, x, q_acc, event, width


def run(sc: Scenario, *, controller: Controller | None = None,
        solver: Solver = Solver.CVODES,
        backend: EngineBackend = EngineBackend.AUTO) -> SimResult:
    """Integrate a continuous-time scenario with ``cvodes`` or ``idas``.

    Parameters
    ----------
    sc : Scenario
        Continuous mode; a closed loop :func:`~runtime.sim.engine.unsupported` accepts.
    controller : Controller, optional
        The guarded law used on the output grid (default: built from the scenario).
    solver : Solver
        ``CVODES`` (the reference) or ``IDAS`` (its cross-check).
    backend : EngineBackend
        ``AUTO`` (default): the compiled engine (generated C, CVODES driven from C), or
        CasADi's integrator in the SX virtual machine after a RuntimeWarning if it
        cannot be built; ``COMPILED`` (an error instead); ``CASADI`` (the SX virtual
        machine).  IDAS always runs in the SX virtual machine.

    Returns
    -------
    SimResult
        ``status`` ``completed``, ``domain_error`` / ``nonfinite`` (the state left
        the domain: the reason names the margin and brackets the time) or
        ``solver_failure`` (the reason gives SUNDIALS' flag and message).
    """
    wall0 = time.perf_counter()
    integ = sc.integration
    if controller is None:
        controller = Controller(sc.controller, sc.h)
    tol = Tolerances(integ.rtol, integ.atol)
    loop, ints, guard = _prepared(sc, solver, tol, controller, backend)
    h = integ.record_interval
    n_grid = max(0, math.floor(integ.t_final / h + 1e-9))
    tail = integ.t_final - n_grid * h
    x0 = _initial_state(sc)
    status, reason = RunStatus.COMPLETED, ""
    t = np.zeros(1)
    X = x0[:, None]
    Qs = np.zeros((2, 1))
    event = None
    batch0, _ = guard(t, X)
    if not batch0.ok[0]:
        t, X, Qs = t[:0], X[:, :0], Qs[:, :0]
        event = ("domain", batch0.message(0))
    try:
        if event is None:
            parts = [(h, n_grid)] if n_grid else []
            if tail > 1e-9 * h:
                parts.append((tail, 1))
            for H, m in parts:
                Xn, Qn, fail = ints.advance(X[:, -1], float(t[-1]), H, m)
                k = Xn.shape[1]
                t = np.r_[t, t[-1] + H * np.arange(1, k + 1)]
                X, Qs = np.hstack([X, Xn]), np.hstack([Qs, Qn])
                if fail is not None:
                    event = ("solver", fail, H)
                    break
    except KeyboardInterrupt:
        status, reason = RunStatus.INTERRUPTED, "KeyboardInterrupt"
    batch, inputs = guard(t, X) if len(t) else (None, None)
    n_checked = len(t)
    if batch is not None:
        failed = np.flatnonzero(~batch.ok)
        if failed.size:  # the first sample outside the domain
            k = int(failed[0])
            event = ("domain", batch.message(k), float(t[k] - t[k - 1]))
            t, X, Qs = t[:k], X[:, :k], Qs[:, :k]
    # A work limit (TOO_MUCH_WORK) is not a point event: refining its interval would only
    # spend the step budget again per sub-interval, so it is reported on the grid.
    work_limit = (event is not None and event[0] == "solver"
                  and event[1].flag.endswith("TOO_MUCH_WORK"))
    if event is not None and len(t) and not work_limit:
        kind = event[0]
        width = event[2] if len(event) > 2 else 0.0
        fail = event[1] if kind == "solver" else None
        t_last, x_last, q_acc, located, bracket = _locate(ints, guard, X[:, -1],
                                                          float(t[-1]), width, fail)
        if located is not None:
            kind = located[0]
            event = (kind, located[1])
        if t_last > t[-1]:
            t, X = np.r_[t, t_last], np.hstack([X, x_last[:, None]])
            Qs = np.hstack([Qs, q_acc[:, None]])
    else:
        bracket = 0.0
    if event is not None:
        kind, what = event[0], event[1]
        t_end = float(t[-1]) if len(t) else 0.0
        if kind == "domain":
            status = (RunStatus.NONFINITE if what.startswith("NonFiniteOutputError")
                      else RunStatus.DOMAIN_ERROR)
            reason = (f"{what} (left the domain within {bracket:.2g} s after "
                      f"t = {t_end:.9g} s, the last state inside)" if len(t) else what)
        else:
            status = RunStatus.SOLVER_FAILURE
            reason = (f"{solver.value} failed after t = {t_end:.9g} s (the last accepted "
                      f"state, inside the domain): {what}; no result beyond it")
    k_end = _past_the_end(sc, loop, X)
    if k_end is not None:  # an open path ended before the horizon (or the event above)
        t, X, Qs = t[:k_end], X[:, :k_end], Qs[:, :k_end]
        status = RunStatus.END_OF_PATH
        reason = (f"reached the end of the path (s > length - {END_MARGIN:g} m = "
                  f"{sc.path.path.length - END_MARGIN:.6g} m) after t = {t[-1]:.9g} s")
    if len(t) and len(t) != n_checked:
        batch, inputs = guard(t, X)
    if status is RunStatus.SOLVER_FAILURE and len(t):
        chi = batch.column("chi")[-1]
        reason += (f" (there chi = {chi:.3g}: the robust gain chi^2/delta2 ~ "
                   f"{chi * chi / sc.controller.delta2:.2g} outruns the solver; see "
                   "docs/simulation.md, 'Where the reference is not reliable')")
    sim_wall = time.perf_counter() - wall0
    peaks = refine_extrema(ints, t, X, batch.tau) if len(t) else {}
    channels = _channels(sc, loop, t, X, Qs, batch, inputs)
    wall = time.perf_counter() - wall0
    meta = _metadata(sc, solver, tol, ints, h, t, wall, sim_wall, peaks, controller, channels,
                     loop.controller)
    result = SimResult(t, channels, status, reason, meta)
    from runtime.sim.loop._diagnostics import stiffness

    meta["stiffness"] = stiffness(result, sc)
    return result


def _channels(sc, loop, t, X, Qs, batch, inputs) -> dict[str, np.ndarray]:
    n = len(t)
    if not n:
        return {name: np.full(n, np.nan) for name in CHANNELS}
    ch: dict[str, np.ndarray] = {}
    q, v, est, ref, path, forces = inputs
    if loop.frame is Frame.WORLD:
        ch["x"], ch["y"], ch["psi"] = X[0], X[1], X[2]
        s = q[:, 0]
        L = sc.path.path.length
        if sc.path.path.closed and math.isfinite(L):
            s = np.unwrap(s, period=L)
            s0 = _initial_s(sc)
            s = s + L * round((s0 - s[0]) / L)
        ch["s"] = s
    else:
        ch["s"] = q[:, 0]
        ch["x"], ch["y"], ch["psi"] = world_pose(sc.path.path, q[:, 0], q[:, 1], q[:, 2])
    ch["d"], ch["theta"], ch["beta"] = q[:, 1], q[:, 2], q[:, 3]
    ch["v1"], ch["v2"] = v[:, 0], v[:, 1]
    for j, name in enumerate(_EST.entries):
        ch[name] = est[:, j]
    ch["tau1"], ch["tau2"] = batch.tau[:, 0], batch.tau[:, 1]
    dt = np.diff(t, prepend=np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        avg = Qs / dt
    avg[:, 0] = batch.tau[0]
    ch["tau1_avg"], ch["tau2_avg"] = avg[0], avg[1]
    for j, name in enumerate(_EST.entries):
        ch[f"{name}_dot"] = batch.est_dot[:, j]
    ch["v1_ref"], ch["v1_ref_dot"] = ref[:, 0], ref[:, 1]
    ch["curv"] = path[:, 0]
    ch["tau_dist1"], ch["tau_dist2"] = forces[:, 0], forces[:, 1]
    for j, name in enumerate(CHANNELS[len(BASE_CHANNELS):]):
        ch[name] = batch.diag[:, j]
    missing = [name for name in CHANNELS if name not in ch]
    if missing:  # a channel this engine does not compute (none today): NaN, never absent
        nan = np.full(n, np.nan)
        ch.update({name: nan.copy() for name in missing})
    return {name: ch[name] for name in CHANNELS}


def _initial_s(sc: Scenario) -> float:
    if sc.initial.q is not None:
        return sc.initial.q[0]
    x, y, psi = sc.initial.pose
    return sc.path.path.project(x, y, psi, None)[0]


def _past_the_end(sc: Scenario, loop, X: np.ndarray) -> int | None:
    """Index of the first sample beyond the end of an open finite path (path frame: the
    Python loop's ``END_MARGIN`` before the end), or None."""
    path = sc.path.path
    if path.closed or not math.isfinite(path.length) or loop.frame is not Frame.PATH:
        return None
    beyond = np.flatnonzero(X[0] > path.length - END_MARGIN)
    return int(beyond[0]) if beyond.size and beyond[0] > 0 else None


def _metadata(sc, solver, tol, ints, h, t, wall, sim_wall, peaks, controller, ch, law):
    integ = sc.integration
    stats = dict(ints.stats)
    integrator = {"name": solver.value, "rtol": tol.rtol, "atol": tol.atol,
                  "max_steps_per_interval": tol.max_steps, "output_interval": h,
                  "jacobian": ints.jacobian,
                  "projection": "sliding (Filippov) form, est_dot of the generated law",
                  "law": law, **ints.description, **stats}
    ext = {}
    for name in ("tau1", "tau2"):
        if name in peaks:
            ext[name] = [peaks[name]["min"], peaks[name]["max"]]
    for name in _EST.entries:
        if len(t):
            ext[name] = [float(np.min(ch[name])), float(np.max(ch[name]))]
    return {
        "scenario": sc.to_dict(), "path": sc.path.describe(), "dt": None, "Ts": integ.Ts,
        "mode": integ.mode.value,
        "frame": integ.frame.value, "steps": stats["steps"],
        "t_end": float(t[-1]) if len(t) else 0.0,
        "wall_time_s": wall, "simulation_wall_time_s": sim_wall,
        "steps_per_s": stats["steps"] / sim_wall if sim_wall > 0 else math.nan,
        "integrator": integrator, "peaks": peaks,
        "controller_backend": controller.backend.value, "plant_backend": ints.name,
        "estimate_bounds": [list(b) for b in sc.controller.estimate_bounds],
        "extrema": ext, "generated": artifacts.layout().stamp,
    }
