"""One sampled-data run and its metrics: what every table row and campaign point reports."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from runtime.control.params import LawVariant
from runtime.sim.hooks import HookedController, Hooks
from runtime.sim.plant import RobotParams
from runtime.sim.scenario import Mode, Scenario
from runtime.studies.robustness import Ball, time_to_ball, u1_error

#: The metrics' "late" window starts here [s] (the issue's "after 5 s").
T_LATE = 5.0
#: Nominal plant substep [s]: the controller period is split into ceil(Ts / H) RK4 steps
#: of the plant with the torque held; the convergence check halves it.
SUBSTEP = 2.5e-4


def substeps(Ts: float, substep: float = SUBSTEP) -> int:
    """Plant RK4 steps per controller period (at least one, each at most ``substep``)."""
    return max(1, math.ceil(Ts / substep - 1e-9))


def scenario(base: Scenario, *, variant: LawVariant, Ts: float, delay: int,
             robot: RobotParams | None = None, t_final: float | None = None,
             substep: float = SUBSTEP, controller: dict | None = None) -> Scenario:
    """``base`` in sampled mode (world frame), the variant's law, the plant substepped."""
    n = substeps(Ts, substep)
    ctrl = base.controller.with_variant(variant)
    if controller:
        ctrl = dataclasses.replace(ctrl, **controller)
    integ = {"mode": Mode.SAMPLED, "Ts": Ts, "dt": Ts / n, "delay_samples": delay,
             "record_interval": Ts, "frame": base.integration.frame}
    if t_final is not None:
        integ["t_final"] = t_final
    sc = base.replace(controller=ctrl, integration=integ)
    return sc if robot is None else sc.replace(robot=robot)


def run_metrics(sc: Scenario, *, hooks: Hooks | None = None, ball: Ball | None = None,
                t_late: float = T_LATE) -> dict:
    """Simulate ``sc`` and summarize: completion, late errors, torques, time to the ball.

    Every recorded sample is a controller sample (``record_interval = Ts``), so the
    total variation of the held torque is exact.  Late metrics are None when the run
    ended before ``t_late``.
    """
    from runtime.sim.loop import simulate

    ball = Ball() if ball is None else ball
    ctrl = None if hooks is None else HookedController(sc.controller, sc.h, hooks=hooks)
    t0 = time.perf_counter()
    res = simulate(sc, controller=ctrl)
    wall = time.perf_counter() - t0
    t, d, th, v1 = res.t, res["d"], res["theta"], res["v1"]
    v1_ref = sc.speed(0.0)[0]
    u1e = u1_error(d, th, v1, res["curv"], v1_ref)
    completed = res.status.ok
    late = t >= t_late
    has_late = completed and late.sum() > 1

    def late_max(x):
        return float(np.abs(x[late]).max()) if has_late else None

    ext = res.metadata["extrema"]
    tv = None
    if has_late:
        tau2 = res["tau2"][late]
        tv = float(np.abs(np.diff(tau2)).sum() / (t[late][-1] - t[late][0]))
    inside = ball.inside(d, th, u1e)
    t_ball = time_to_ball(t, inside) if completed else math.nan
    limited = None
    if "limited1" in res.channels:
        lim = np.maximum(res["limited1"], res["limited2"])
        limited = float(np.mean(lim > 0)) if len(lim) else 0.0
    return {
        "completed": completed, "status": res.status.value, "reason": res.reason,
        "t_end": float(t[-1]) if len(t) else 0.0,
        "d_max_late": late_max(d), "theta_max_late": late_max(th),
        "u1_error_max_late": late_max(u1e),
        "peak_tau": [max(abs(v) for v in ext[k]) if k in ext else None
                     for k in ("tau1", "tau2")],
        "tau2_tv_late": tv,
        "tau1_tv_late": (float(np.abs(np.diff(res["tau1"][late])).sum()
                               / (t[late][-1] - t[late][0])) if has_late else None),
        "t_ball": None if math.isnan(t_ball) else t_ball,
        "in_ball": bool(completed and not math.isnan(t_ball)),
        "final_abs_d": float(abs(d[-1])) if len(d) else None,
        "bhat_range": ext.get("bhat"), "chat_range": ext.get("chat"),
        "limited_fraction": limited,
        "peak_demand": [float(np.abs(res[k]).max()) if len(t) else None
                        for k in ("tau_raw1", "tau_raw2")],
        "wall_s": wall,
    }
