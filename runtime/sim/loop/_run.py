"""The entry point :func:`simulate` and the run object that joins the two loops."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import tqdm

from runtime.control import artifacts, errors
from runtime.control.controller import Backend, Controller
from runtime.sim import paths
from runtime.sim.geometry import NonFinitePose, fast_geometry
from runtime.sim.hooks import HookedController, Hooks
from runtime.sim.loop._common import (
    END_MARGIN,
    Disturbance,
    _Recorder,
    _Stop,
    uncertainty,
    world_pose,
)
from runtime.sim.loop._continuous import _Continuous
from runtime.sim.loop._diagnostics import stiffness
from runtime.sim.loop._sampled import _Sampled
from runtime.sim.plant import Plant
from runtime.sim.result import RunStatus, SimResult
from runtime.sim.scenario import Frame, Mode, Scenario, Solver


def simulate(scenario: Scenario, *, progress: bool = False, disturbance: Disturbance | None = None,
             controller: Controller | None = None, plant: Plant | None = None,
             backend: Backend = Backend.AUTO, cache_dir=None) -> SimResult:
    """Run a scenario and return its :class:`~runtime.sim.result.SimResult`.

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

    Notes
    -----
    ``integration.solver`` picks the integrator: ``cvodes`` (the default for a
    continuous-time scenario whose closed loop :mod:`runtime.sim.engine` has in
    closed form) and ``idas`` run in :func:`runtime.sim.engine.run`; ``rk4`` (the
    default in sampled mode, and where the engine does not apply: its reason is
    in ``metadata["integrator"]["why"]``) is the fixed-step loop of this module.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario={scenario!r}: must be a Scenario")
    t0 = time.perf_counter()
    result = _simulate(scenario, progress, disturbance, controller, plant, backend, cache_dir)
    # The whole call: the controller (and its build cache), every attempt of an
    # automatic step, the integration, the law on the output grid, the peaks.
    result.metadata["simulate_wall_s"] = time.perf_counter() - t0
    return result


def _simulate(scenario, progress, disturbance, controller, plant, backend, cache_dir):
    if controller is not None and (controller.params != scenario.controller
                                   or controller.h != scenario.h):
        raise ValueError("controller: its params/h differ from the scenario's")
    if plant is not None and plant.robot != scenario.robot:
        raise ValueError("plant: its robot differs from the scenario's")
    if controller is None:
        hooks = scenario_hooks(scenario)
        if hooks is None:
            controller = Controller(scenario.controller, scenario.h, backend=backend,
                                    cache_dir=cache_dir)
        else:
            controller = HookedController(scenario.controller, scenario.h, hooks=hooks,
                                          backend=backend, cache_dir=cache_dir)
    solver, why = choose_solver(scenario, disturbance, controller)
    if solver is not Solver.RK4:
        from runtime.sim import engine

        return engine.run(scenario, controller=controller, solver=solver)
    if plant is None:
        plant = Plant(scenario.robot, backend=backend, cache_dir=cache_dir)
    gen = uncertainty(scenario, disturbance)

    def run_rk4(sc: Scenario) -> SimResult:
        result = _Loop(sc, controller, plant, gen).run(progress)
        result.metadata["integrator"] = {"name": Solver.RK4.value, "dt": sc.integration.dt,
                                         "steps": result.metadata["steps"],
                                         "rhs_evaluations": 4 * result.metadata["steps"]}
        if why:
            result.metadata["integrator"]["why"] = why
        return result

    return resolve_step(scenario, run_rk4)


def scenario_hooks(scenario: Scenario) -> Hooks | None:
    """The scenario's ``[noise]`` and ``[saturation]`` as :class:`~runtime.sim.hooks.Hooks`."""
    noise, sat = scenario.noise, scenario.saturation
    if noise is None and sat is None:
        return None
    return Hooks(noise_sigma=None if noise is None else noise.sigma,
                 noise_hold=1 if noise is None else noise.hold,
                 seed=0 if noise is None else noise.seed,
                 torque_limit=None if sat is None else sat.torque_limit)


#: Largest number of re-runs with a finer automatic step.
MAX_REFINEMENTS = 3
#: Safety factor on the stiffness estimate's step limit when refining.
REFINE_SAFETY = 0.5


def resolve_step(scenario: Scenario, run) -> SimResult:
    """Run ``run(scenario)``; with an automatic step (``integration.dt_auto``) in
    continuous mode, re-run at ``REFINE_SAFETY`` times the stiffness estimate's step
    limit while the run is not resolved (at most :data:`MAX_REFINEMENTS` times).

    Engine-agnostic: ``run`` is any callable returning a :class:`SimResult` whose
    ``metadata["stiffness"]`` carries ``resolved`` and ``step_limit`` (an adaptive
    engine reports ``resolved = True`` and is run once).  Every attempt is listed in
    ``metadata["step_selection"]``.
    """
    result = run(scenario)
    integ = scenario.integration
    attempts = [_attempt(result, integ.dt)]
    if integ.dt_auto and integ.mode is Mode.CONTINUOUS:
        for _ in range(MAX_REFINEMENTS):
            stiff = result.metadata.get("stiffness", {})
            if stiff.get("resolved") is not False or not stiff.get("step_limit"):
                break
            target = REFINE_SAFETY * stiff["step_limit"]
            # A divisor of the record interval, so that the samples stay on the grid.
            rec = integ.record_interval
            dt = rec / math.ceil(rec / target)
            integ = dataclasses.replace(integ, dt=dt, record_interval=rec, dt_auto=True)
            scenario = dataclasses.replace(scenario, integration=integ)
            result = run(scenario)
            attempts.append(_attempt(result, dt))
    result.metadata["step_selection"] = {"auto": integ.dt_auto, "attempts": attempts}
    return result


def _attempt(result: SimResult, dt: float) -> dict:
    stiff = result.metadata.get("stiffness", {})
    return {"dt": dt, "status": result.status.value, "resolved": stiff.get("resolved"),
            "step_limit": stiff.get("step_limit"),
            "wall_time_s": result.metadata.get("wall_time_s")}


def choose_solver(scenario: Scenario, disturbance: Disturbance | None = None,
                  controller: Controller | None = None) -> tuple[Solver, str]:
    """The integrator of a run and, when ``rk4`` replaces the default, why.

    ``integration.solver`` when given (``cvodes``/``idas`` on a closed loop the
    engine cannot form raise ``ValueError`` with the reason); else ``rk4`` in
    sampled mode and ``cvodes`` in continuous mode where the engine applies.
    """
    from runtime.sim.engine import unsupported

    integ = scenario.integration
    if integ.mode is Mode.SAMPLED:
        return Solver.RK4, ""
    why = unsupported(scenario)
    if why is None and disturbance is not None:
        why = "a Python disturbance callable has no CasADi form"
    if why is None and controller is not None and type(controller) is not Controller:
        why = (f"a {type(controller).__name__} (noise, saturation) acts on the law in the "
               "Python loop")
    if integ.solver is None:
        return (Solver.RK4, why) if why else (Solver.CVODES, "")
    if integ.solver is not Solver.RK4 and why:
        raise ValueError(f"integration.solver = {integ.solver.value!r}: {why}; use 'rk4'")
    return integ.solver, ""


class _Loop(_Continuous, _Sampled):
    """Kernels, memoryviews and closures of one run."""

    def __init__(self, sc: Scenario, controller: Controller, plant: Plant,
                 gen: Disturbance | None):
        self.sc, self.controller, self.plant, self.gen = sc, controller, plant, gen
        self.path = sc.path.path
        self.kernel = controller.kernel()
        world = sc.integration.frame is Frame.WORLD
        # With a computation delay the plant reads the torque the loop releases
        # (runtime.sim.loop._sampled), otherwise straight from the controller.
        self.tau_applied = (np.zeros(2) if sc.integration.delay_samples
                            else self.kernel.tau)
        self.pk = plant.kernel("plant_world" if world else "plant_path",
                               bind={"tau": self.tau_applied})
        (self.bl, self.bu), (self.cl, self.cu) = sc.controller.estimate_bounds
        lo, hi = sc.controller.estimate_box
        self.wl1, self.wu1, self.wl2, self.wu2 = lo[2], hi[2], lo[3], hi[3]
        self.geometry = fast_geometry(self.path)
        self.project = self.geometry.project
        self.const_curv = self.geometry.constant
        self.ext = {"tau1": [math.inf, -math.inf], "tau2": [math.inf, -math.inf],
                    "bhat": [math.inf, -math.inf], "chat": [math.inf, -math.inf],
                    "what1": [math.inf, -math.inf], "what2": [math.inf, -math.inf]}
        L = self.path.length
        self.s_end = L - END_MARGIN if (math.isfinite(L) and not self.path.closed) else math.inf

    # -- shared pieces ------------------------------------------------------------

    def _initial(self) -> tuple[list[float], float]:
        """World or path state vector (10) and the initial ``s`` (warm start)."""
        sc, init = self.sc, self.sc.initial
        if init.q is not None:
            s, d, th, beta = init.q
            x, y, psi = (float(a) for a in world_pose(self.path, s, d, th))
        else:
            x, y, psi = init.pose
            beta = init.beta
            s, d, th = self.project(x, y, psi, None)
        v1, v2 = init.v
        est = [float(e) for e in sc.est0]
        if sc.integration.frame is Frame.WORLD:
            return [x, y, psi, beta, v1, v2, *est], s
        return [s, d, th, beta, v1, v2, *est], s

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
            "dt": integ.dt, "Ts": integ.Ts, "delay_samples": integ.delay_samples,
            "mode": integ.mode.value,
            "frame": integ.frame.value, "steps": done, "t_end": done * integ.dt,
            "wall_time_s": wall, "steps_per_s": done / wall if wall > 0 else math.nan,
            "controller_backend": self.controller.backend.value,
            "plant_backend": self.plant.backend.value,
            "estimate_bounds": [list(b) for b in sc.controller.estimate_bounds],
            "path": sc.path.describe(),
            "extrema": {k: v for k, v in self.ext.items() if v[0] <= v[1]},
            "generated": artifacts.layout().stamp,
        }
        result = SimResult(t, channels, status, reason, meta)
        meta["stiffness"] = stiffness(result, sc)
        return result
