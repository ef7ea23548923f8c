"""The measures of one run (one row of ``compare.json``).

Late window: ``t >= case.t_late`` (10 s; every controller that tracks is settled
by then, the paper's law from ~1 s).  Settling time: the first time after which
the run stays in the robustness campaign's ball (:class:`runtime.studies.robustness.Ball`:
|d| <= 5 cm, |theta| <= 0.05 rad, |u1 - v1*| <= 5 cm/s) to its end; null if it
does not end inside.  Torques are the applied ones (after the actuator limit).
Compute time: wall time of the controller call, per update at the controller's own
rate (``step_us_*``; for the MPC the NLP set-up and IPOPT solve plus that tick's
low-level loops) and, for the MPC, of the 1 kHz low-level calls in between.
"""

from __future__ import annotations

import math

import numpy as np

from runtime.studies.compare.cases import Case
from runtime.studies.compare.loop import Run
from runtime.studies.robustness import Ball, time_to_ball, u1_error

BALL = Ball()


def _f(x) -> float | None:
    """JSON-friendly float (NaN and inf as None)."""
    x = float(x)
    return x if math.isfinite(x) else None


def jsonable(obj):
    """``obj`` with every non-finite float as None (JSON has no NaN or inf)."""
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return _f(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def _max_abs(x) -> float:
    return float(np.max(np.abs(x))) if len(x) else math.nan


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
    dur = float(t[lw][-1] - t[lw][0]) if lw.sum() > 1 else math.nan
    tv = float(np.sum(np.abs(np.diff(tau2[lw])))) / dur if lw.sum() > 1 else math.nan
    ns = D["step_ns"]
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
        "v1_error_max_late": _f(_max_abs(D["v1"][lw] - D["v_ref"][lw])),
        "settling_time": _f(settle),
        "peak_tau": [_f(_max_abs(D["tau1"])), _f(_max_abs(D["tau2"]))],
        "rms_tau": [_f(_rms(D["tau1"])), _f(_rms(tau2))],
        "rms_tau_late": [_f(_rms(D["tau1"][lw])), _f(_rms(tau2[lw]))],
        "peak_tau_demand": [_f(_max_abs(D["tau1_demand"])), _f(_max_abs(D["tau2_demand"]))],
        "limited_fraction": _f(limited.mean()) if len(t) else None,
        "tau2_tv_late": _f(tv),
        "rate_hz": _f(run.rate_hz),
        "step_us_median": _f(np.median(us_upd)) if len(us_upd) else None,
        "step_us_p99": _f(np.percentile(us_upd, 99)) if len(us_upd) else None,
        "lowlevel_us_median": _f(np.median(us_low)) if len(us_low) else None,
        "cpu_load": _f(ns.sum() / 1e9 / t[-1]) if len(t) and t[-1] > 0 else None,
        "wall_s": _f(run.wall_s),
    }
    st = run.stats
    if "solve_s" in st:
        sol, it = st["solve_s"] * 1e3, st["iterations"]
        cpu = st["solve_cpu_s"] * 1e3
        out.update(solve_ms_median=_f(np.median(sol)), solve_ms_p99=_f(np.percentile(sol, 99)),
                   solve_cpu_ms_median=_f(np.median(cpu)),
                   solve_cpu_ms_p99=_f(np.percentile(cpu, 99)),
                   solve_ms_max=_f(sol.max()), iterations_median=_f(np.median(it)),
                   iterations_max=int(it.max()), solves=int(len(sol)),
                   solve_failures=len(st["failures"]), failures=st["failures"][:10])
    if "front_axle_d" in st:
        e = st["front_axle_d"]
        n = min(len(e), len(lw))
        out["front_axle_d_max_late"] = _f(_max_abs(e[:n][lw[:n]]))
    if "bhat_final" in st:
        out["bhat_final"] = _f(st["bhat_final"])
    return out
