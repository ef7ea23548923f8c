"""The sweep's runs, one process per core: a :class:`~.scenarios.Run` in, its row out.

A MuJoCo run is :func:`~.loop.run_mujoco` on the car of the run; a plant run is the
comparison's closed loop (:func:`runtime.studies.compare.loop.run_case`: RK4 on the
project's derived plant at 0.25 ms, ZOH at 1 kHz), the same controllers through the
same Tracker interface, with the same sensor noise and actuator limit.  Rows keep
the order of the design; the MPC runs start first (they take longest, :data:`.controllers.SLOW`).
"""

from __future__ import annotations

import concurrent.futures
import math
import multiprocessing
import time
from collections.abc import Callable, Sequence

import numpy as np

from runtime.studies.compare.cases import Case
from runtime.studies.compare.loop import run_case
from runtime.studies.physics import controllers, metrics, scenarios
from runtime.studies.physics.loop import PhysicsCase, run_mujoco
from runtime.studies.physics.scenarios import SEED, T_FINAL, T_LATE, TIMESTEP, Run

#: Channels the plant's runs lack (no slip, no tilt, no stop on the derived plant).
_PLANT_ZEROS = ("v_lat", "front_slip", "tilt", "steer_stop")


def physics_case(run: Run, timestep: float = TIMESTEP, t_final: float = T_FINAL,
                 t_late: float = T_LATE) -> PhysicsCase:
    """The MuJoCo case of ``run``."""
    return PhysicsCase(run.scenario, scenarios.scenario(run.scenario, run.v1_ref),
                       run.car(timestep), t_final=t_final, tau_max=run.tau_max,
                       noise_sigma=run.noise_sigma, seed=SEED, t_late=t_late)


def plant_case(run: Run, t_final: float = T_FINAL, t_late: float = T_LATE) -> Case:
    """The comparison's case of ``run`` (the project's plant)."""
    return Case(run.scenario, scenarios.scenario(run.scenario, run.v1_ref), t_final=t_final,
                noise_sigma=run.noise_sigma, tau_max=run.tau_max, seed=SEED, t_late=t_late)


def execute(run: Run, timestep: float = TIMESTEP, t_final: float = T_FINAL,
            t_late: float = T_LATE, keep: Sequence[str] = ()) -> tuple[dict, dict]:
    """Run ``run``; returns its row and the recorded channels named in ``keep``."""
    make: Callable = lambda k: controllers.make(run.controller, k)  # noqa: E731
    if run.engine == "mujoco":
        case = physics_case(run, timestep, t_final, t_late)
        res = run_mujoco(case, make)
        data, completed, status, reason = res.data, res.completed, res.status, res.reason
        cpu, stats = res.cpu_s, res.stats
        tau_max = case.tau_max
    elif run.engine == "plant":
        case = plant_case(run, t_final, t_late)
        cpu = time.process_time()
        res = run_case(case, make)
        cpu = time.process_time() - cpu
        data = dict(res.data)
        n = len(data["t"])
        for k in _PLANT_ZEROS:
            data[k] = np.zeros(n)
        completed, status, reason, stats = res.completed, res.status, res.reason, res.stats
        tau_max = case.tau_max
    else:
        raise ValueError(f"engine={run.engine!r}: must be 'mujoco' or 'plant'")
    row = metrics.row(engine=run.engine, controller=run.controller, scenario=run.scenario,
                      mu=run.mu, v1_ref=run.v1_ref, beta_limit=run.beta_limit,
                      noise=run.noise, t_late=t_late, tau_max=tau_max, data=data,
                      completed=completed, status=status, reason=reason, cpu_s=cpu,
                      stats=stats, curv_max=scenarios.curvature_max(run.scenario))
    return row, {k: data[k] for k in keep}


def _task(job: tuple[Run, float]) -> dict:
    return execute(job[0], job[1])[0]


def run_all(runs: Sequence[Run], processes: int, log=print,
            timesteps: Sequence[float] | None = None) -> list[dict]:
    """The rows of ``runs`` (in their order), on ``processes`` processes; ``timesteps``:
    the physics step of each run (default the sweep's)."""
    steps = [TIMESTEP] * len(runs) if timesteps is None else list(timesteps)
    jobs = list(zip(runs, steps, strict=True))
    order = sorted(range(len(runs)), key=lambda i: runs[i].controller not in controllers.SLOW)
    rows: dict[int, dict] = {}
    t0 = time.perf_counter()
    if processes <= 1:
        for n, i in enumerate(order, 1):
            rows[i] = _task(jobs[i])
            _log(log, n, len(runs), rows[i], t0)
    else:
        ctx = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(processes, mp_context=ctx) as pool:
            futs = {pool.submit(_task, jobs[i]): i for i in order}
            for n, f in enumerate(concurrent.futures.as_completed(futs), 1):
                rows[futs[f]] = f.result()
                _log(log, n, len(runs), rows[futs[f]], t0)
    return [rows[i] for i in range(len(runs))]


def _log(log, n: int, total: int, r: dict, t0: float) -> None:
    if n % 20 and n != total:
        return
    d = r["d_max_late"]
    log(f"  [{n:4d}/{total}] {time.perf_counter() - t0:6.0f} s  {r['engine']:6s} "
        f"{r['controller']:13s} {r['scenario']:10s} mu={r['mu']} v={r['v1_ref']:g} "
        f"stop={r['beta_limit']} noise={r['noise']}: {r['status']}"
        + ("" if d is None or not math.isfinite(d) else f", late max|d| {d * 1e3:.1f} mm"))
