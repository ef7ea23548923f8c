"""The measures of one run (one row of ``compare.json``) and of a far start.

Late window: ``t >= case.t_late`` (10 s; 25 s for the load shift, 10 s after it).
Settling time: the first time after which the run stays in the robustness
campaign's ball (:class:`runtime.studies.robustness.Ball`: |d| <= 5 cm, |theta| <=
0.05 rad, |u1 - v1*| <= 5 cm/s) to its end; null if it does not end inside.  Torques
are the limited demands (what the controller's actuator is asked for after the
limit; with a steering-actuator lag the applied one lags it).  Compute: per update at
the controller's own rate, the wall time (``step_us_*``, ``time.perf_counter_ns``)
and the **CPU time of the calling thread** (``cpu_us_median``,
``time.thread_time_ns``) around the whole call, the same way for every controller
(for the MPC the NLP set-up, the IPOPT solve and that tick's low-level loops); the
timer pair itself costs ~1.5 us here (``settings.timer_overhead_us``).
"""

from __future__ import annotations

import math

import numpy as np

from runtime.studies._json import clean
from runtime.studies.compare.cases import FAR_BALL_WINDOW, Case
from runtime.studies.compare.loop import Run
from runtime.studies.robustness import Ball, time_to_ball, u1_error

BALL = Ball()
#: JSON form (NaN and inf as null).
jsonable = clean


def _f(x) -> float | None:
    """JSON-friendly float (NaN and inf as None)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def _max_abs(x) -> float:
    return float(np.max(np.abs(x))) if len(x) else math.nan


def late_tv(t: np.ndarray, x: np.ndarray, late: np.ndarray) -> float:
    """Total variation of ``x`` over the window ``late`` per second of it."""
    if late.sum() < 2:
        return math.nan
    tl = t[late]
    return float(np.sum(np.abs(np.diff(x[late])))) / float(tl[-1] - tl[0])


def row(case: Case, run: Run) -> dict:
    """The measures of ``run`` on ``case``."""
    D = run.data
    t = D["t"]
    late = t >= case.t_late
    reached_late = bool(late.any()) and run.completed
    lw = late if reached_late else np.zeros_like(late)
    u1e = u1_error(D["d"], D["theta"], D["v1"], D["curv"], D["v_ref"])
    inside = BALL.inside(D["d"], D["theta"], u1e)
    settle = time_to_ball(t, inside) if run.completed else math.nan
    tau2 = D["tau2"]
    ns, cpu = D["step_ns"], D["cpu_ns"]
    upd = D["updated"] > 0
    us_upd, us_low = ns[upd] / 1e3, ns[~upd] / 1e3
    lim = case.tau_max
    limited = np.zeros_like(t, dtype=bool)
    for i, key in enumerate(("tau1_demand", "tau2_demand")):
        if math.isfinite(lim[i]):
            limited |= np.abs(D[key]) > lim[i]
    out = {
        "controller": run.controller, "scenario": case.name, "group": case.group,
        "completed": run.completed, "status": run.status, "reason": run.reason,
        "t_end": _f(t[-1]) if len(t) else None,
        "d_rms_late": _f(_rms(D["d"][lw])), "d_max_late": _f(_max_abs(D["d"][lw])),
        "theta_rms_late": _f(_rms(D["theta"][lw])),
        "theta_max_late": _f(_max_abs(D["theta"][lw])),
        "u1_error_max_late": _f(_max_abs(u1e[lw])),
        "u1_error_rms_late": _f(_rms(u1e[lw])),
        "v1_error_max_late": _f(_max_abs(D["v1"][lw] - D["v_ref"][lw])),
        "settling_time": _f(settle),
        "peak_tau": [_f(_max_abs(D["tau1"])), _f(_max_abs(D["tau2"]))],
        "peak_tau_after_1s": [_f(_max_abs(D["tau1"][t >= 1.0])),
                              _f(_max_abs(D["tau2"][t >= 1.0]))],
        "rms_tau": [_f(_rms(D["tau1"])), _f(_rms(tau2))],
        "rms_tau_late": [_f(_rms(D["tau1"][lw])), _f(_rms(tau2[lw]))],
        "peak_tau_demand": [_f(_max_abs(D["tau1_demand"])), _f(_max_abs(D["tau2_demand"]))],
        "limited_fraction": _f(limited.mean()) if len(t) else None,
        "tau2_tv_late": _f(late_tv(t, tau2, lw)),
        "rate_hz": _f(run.rate_hz),
        "step_us_median": _f(np.median(us_upd)) if len(us_upd) else None,
        "step_us_p99": _f(np.percentile(us_upd, 99)) if len(us_upd) else None,
        "cpu_us_median": _f(np.median(cpu[upd]) / 1e3) if upd.any() else None,
        "cpu_us_p99": _f(np.percentile(cpu[upd], 99) / 1e3) if upd.any() else None,
        "cpu_s_total": _f(np.sum(cpu) / 1e9) if len(cpu) else None,
        "lowlevel_us_median": _f(np.median(us_low)) if len(us_low) else None,
        "cpu_load": _f(np.sum(cpu) / 1e9 / t[-1]) if len(t) and t[-1] > 0 else None,
        "wall_s": _f(run.wall_s),
    }
    if case.t_event is not None and run.completed:
        after = t >= case.t_event
        out["d_max_after_event"] = _f(_max_abs(D["d"][after]))
    st = run.stats
    if "solve_s" in st and len(st["solve_s"]):
        sol, it = st["solve_s"] * 1e3, st["iterations"]
        sc = st["solve_cpu_s"] * 1e3
        out.update(solve_ms_median=_f(np.median(sol)), solve_ms_p99=_f(np.percentile(sol, 99)),
                   solve_cpu_ms_median=_f(np.median(sc)),
                   solve_cpu_ms_p99=_f(np.percentile(sc, 99)),
                   solve_ms_max=_f(sol.max()), iterations_median=_f(np.median(it)),
                   iterations_max=int(it.max()), solves=int(len(sol)),
                   solve_failures=len(st["failures"]), failures=st["failures"][:10])
    if "front_axle_e" in st:
        e = st["front_axle_e"]
        n = min(len(e), len(lw))
        out["front_axle_e_max_late"] = _f(_max_abs(e[:n][lw[:n]]))
    for key in ("bhat_final", "w_final", "integral_final"):
        if key in st:
            out[key] = _f(st[key])
    if "est_final" in st:
        out["est_final"] = [_f(x) for x in st["est_final"]]
    return out


def far_outcome(case: Case, run: Run) -> dict:
    """A far start's outcome: ``in_ball`` (completed and inside the ball for the whole
    last :data:`~.cases.FAR_BALL_WINDOW` s), ``limit_respected`` (in the ball and the
    demanded torques never above the actuator limit), the exit, the settling time."""
    D = run.data
    t = D["t"]
    u1e = u1_error(D["d"], D["theta"], D["v1"], D["curv"], D["v_ref"])
    inside = BALL.inside(D["d"], D["theta"], u1e)
    window = t >= case.t_final - FAR_BALL_WINDOW - 1e-9
    in_ball = bool(run.completed and len(t) and t[-1] >= case.t_final - 1e-9
                   and inside[window].all())
    lim = case.tau_max
    over = max((float(np.max(np.abs(D[k]) / lim[i])) for i, k in
                enumerate(("tau1_demand", "tau2_demand")) if math.isfinite(lim[i])),
               default=0.0) if len(t) else 0.0
    return {"case": case.name, "controller": run.controller, "status": run.status,
            "reason": run.reason, "in_ball": in_ball,
            "limit_respected": bool(in_ball and over <= 1.0),
            "peak_demand_over_limit": _f(over),
            "settling_time": _f(time_to_ball(t, inside)) if in_ball else None,
            "t_end": _f(t[-1]) if len(t) else None}
