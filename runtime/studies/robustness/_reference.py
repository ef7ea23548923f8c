"""Continuous-time runs of the campaign on the reference integrator (CVODES).

Parts 1, 3 and 4 ask what the paper's continuous-time law does; the fixed-step RK4
rollout they used misreports that far from the path (docs/simulation.md: its domain
exits are diverged steps, its torque peaks unconverged).  Here every such run is a
:class:`~runtime.sim.scenario.Scenario` on :func:`runtime.sim.engine.run` (path
frame, the default tolerances), summarised into the record the campaign reports.
A run ends ``completed``, ``domain_error`` (a genuine exit, located to nanoseconds
and named by its margin) or ``solver_failure`` (SUNDIALS could not follow the
solution: whether the loop stays in the domain is then *not established*, the
record says so and counts it apart from the exits).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import multiprocessing
import os
import re
import time
from collections.abc import Sequence

import numpy as np
import tqdm

from runtime.sim.rollout import CurvatureFamily, RolloutCase
from runtime.sim.scenario import (
    InitialState,
    Integration,
    PathKind,
    PathSpec,
    Scenario,
    SpeedProfile,
)
from runtime.studies.robustness._ball import Ball, error_metrics, u1_error

#: The statuses of a reference run.
COMPLETED, DOMAIN_ERROR, SOLVER_FAILURE = "completed", "domain_error", "solver_failure"


def scenario_of(name: str, case: RolloutCase, record_interval: float | None = 1e-3,
                tolerances: tuple[float, float] | None = None,
                dt: float | None = None) -> Scenario:
    """The :class:`Scenario` of a rollout case (constant speed, flat ground, path frame);
    ``record_interval=None`` is the integration's automatic grid, ``dt`` its RK4 step."""
    fam = case.path
    if not isinstance(fam, CurvatureFamily):
        raise ValueError(f"{name}: the reference runs of the campaign take a closed-form path")
    if fam.a == 0.0:
        path = PathSpec(PathKind.CIRCLE, {"radius": 1.0 / fam.k0, "ccw": fam.k0 > 0})
    else:
        if fam.k0 != 0.0:
            raise ValueError(f"{name}: curvature offset k0 = {fam.k0} has no scenario path")
        path = PathSpec(PathKind.SINUSOIDAL, {"amplitude": fam.a, "wavelength": fam.wavelength})
    integ = dict(t_final=case.t_final, record_interval=record_interval)
    if tolerances is not None:
        integ.update(rtol=tolerances[0], atol=tolerances[1])
    if dt is not None:
        integ.update(dt=dt)
    return Scenario(name=name, path=path, speed=SpeedProfile(v=case.v1_ref),
                    initial=InitialState(q=case.q0, v=case.v0, bhat=case.est0[0],
                                         chat=case.est0[1]),
                    robot=case.robot, controller=case.controller,
                    integration=Integration(**integ))


def run_reference(case: RolloutCase, ball: Ball, window: float, *,
                  record_interval: float = 1e-3,
                  tolerances: tuple[float, float] | None = None) -> dict:
    """One case on CVODES, summarised (the keys of the campaign's run records)."""
    from runtime.sim.engine import run

    t0 = time.perf_counter()
    res = run(scenario_of("case", case, record_interval, tolerances))
    status = res.status.value
    match = re.search(r"\b((?:CV|IDA)_[A-Z_]+)\b", res.reason)
    flag = match.group(1) if match else None
    n = len(res.t)
    rec: dict = {"status": status, "flag": flag,
                 "stays_in_domain": status == COMPLETED, "t_end": float(res.t[-1]) if n else 0.0,
                 "steps": res.metadata["integrator"].get("steps"),
                 "wall_s": time.perf_counter() - t0,
                 "exit": None if status == COMPLETED else {
                     "reason": status if flag is None else flag, "condition": status,
                     "time": float(res.t[-1]) if n else 0.0, "message": res.reason},
                 "chi0": float(res["chi"][0]) if n else math.nan,
                 "chi_last": float(res["chi"][-1]) if n else math.nan}
    if n == 0:
        rec.update(in_ball=False, finite=False, bhat_range=None, chat_range=None,
                   peak_abs_tau=None, late_peak_abs_tau=None, time_to_ball=math.nan)
        return rec
    t, d, th, v1 = res.t, res["d"], res["theta"], res["v1"]
    u1e = u1_error(d, th, v1, res["curv"], case.v1_ref)
    rec.update(error_metrics(t, d, th, v1, u1e, case.v1_ref, ball, window))
    ext = res.metadata.get("extrema", {})
    peak = [max(abs(v) for v in ext[k]) if k in ext else float(np.abs(res[k]).max())
            for k in ("tau1", "tau2")]
    late = t >= t[-1] - window
    rec.update(bhat_range=[float(res["bhat"].min()), float(res["bhat"].max())],
               chat_range=[float(res["chat"].min()), float(res["chat"].max())],
               peak_abs_tau=peak,
               late_peak_abs_tau=[float(np.abs(res[k][late]).max()) for k in ("tau1", "tau2")]
               if status == COMPLETED else None,
               finite=bool(np.isfinite(d).all() and np.isfinite(res["tau1"]).all()))
    rec["in_ball"] = bool(status == COMPLETED and not math.isnan(rec["time_to_ball"]))
    return rec


def _task(args) -> dict:
    case, ball, window, kw = args
    return run_reference(case, ball, window, **kw)


def run_references(cases: Sequence[RolloutCase], ball: Ball, window: float, *, desc: str,
                   processes: int | None = None, **kw) -> list[dict]:
    """Every case on the reference, over a pool of processes; records in case order."""
    n = processes or len(os.sched_getaffinity(0))
    jobs = [(k, ball, window, kw) for k in cases]
    if n <= 1 or len(jobs) <= 1:
        return [_task(j) for j in tqdm.tqdm(jobs, desc=desc, unit="run", leave=False)]
    ctx = multiprocessing.get_context("spawn")
    out: list[dict | None] = [None] * len(jobs)
    with concurrent.futures.ProcessPoolExecutor(n, mp_context=ctx) as pool, \
            tqdm.tqdm(total=len(jobs), desc=desc, unit="run", leave=False) as bar:
        futs = {pool.submit(_task, j): i for i, j in enumerate(jobs)}
        for f in concurrent.futures.as_completed(futs):
            out[futs[f]] = f.result()
            bar.update()
    return out  # type: ignore[return-value]


def replace_case(case: RolloutCase, **changes) -> RolloutCase:
    return dataclasses.replace(case, **changes)
