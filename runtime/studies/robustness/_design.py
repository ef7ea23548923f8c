"""Part 3: the ball against the design parameters (delta2, b0, c0, delta1, l), on the
reference integrator (CVODES: the step adapts to the boundary layer of any delta2)."""

from __future__ import annotations

import dataclasses

import numpy as np

from runtime.sim.rollout import RolloutCase, Scheme
from runtime.studies.robustness._reference import run_references
from runtime.studies.robustness._settings import Campaign


def design_cases(c: Campaign) -> list[tuple[str, float, RolloutCase]]:
    base = RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=c.record_interval,
                             t_final=c.design_t_final)
    out = []
    for name, values in c.design.items():
        for v in values:
            ctrl, case = base.controller, base
            if name == "delta2":
                case = dataclasses.replace(base, controller=dataclasses.replace(ctrl, delta2=v))
            elif name == "delta1":
                # Leakage relaxes the estimates with time constant 1/delta1: 3 of them.
                T = max(c.design_t_final, round(3 / v))
                case = dataclasses.replace(base, t_final=T, controller=dataclasses.replace(
                    ctrl, delta1=v))
            elif name == "b0":
                case = dataclasses.replace(base, est0=(v, base.est0[1]),
                                           controller=dataclasses.replace(ctrl, b0=v))
            elif name == "c0":
                case = dataclasses.replace(base, est0=(base.est0[0], v),
                                           controller=dataclasses.replace(ctrl, c0=v))
            elif name == "l":
                case = dataclasses.replace(base, robot=dataclasses.replace(base.robot, l=v))
            else:
                raise ValueError(f"design parameter {name!r}: must be one of delta2, delta1, "
                                 "b0, c0, l")
            out.append((name, v, case))
    return out


def design_sweeps(c: Campaign) -> dict:
    items = design_cases(c)
    recs = run_references([k for _, _, k in items], c.ball, c.window,
                          desc="design sweeps (reference)")
    out: dict[str, dict] = {}
    for (name, v, k), rec in zip(items, recs, strict=True):
        b, cc = 1 / k.robot.l, 1 / k.robot.r
        point = {"value": v, "abs_b_minus_b0": abs(b - k.controller.b0),
                 "abs_c_minus_c0": abs(cc - k.controller.c0), "status": rec["status"],
                 "t_final": k.t_final, **{key: rec.get(key) for key in (
                     "stays_in_domain", "in_ball", "final_abs_d", "final_abs_theta",
                     "final_abs_u1_error", "final_abs_v1_error", "late_max_abs_d",
                     "late_max_abs_u1_error", "late_max_abs_v1_error", "time_to_ball",
                     "bhat_range", "chat_range", "peak_abs_tau")}}
        out.setdefault(name, {"points": []})["points"].append(point)
    for name, sw in out.items():
        x = np.array([p["abs_b_minus_b0"] if name in ("b0", "l") else
                      p["abs_c_minus_c0"] if name == "c0" else p["value"]
                      for p in sw["points"]])
        y = np.array([np.nan if p["final_abs_d"] is None else p["final_abs_d"]
                      for p in sw["points"]])
        sw["x"] = {"b0": "|b - b0|", "l": "|b - b0|", "c0": "|c - c0|"}.get(name, name)
        ok = np.isfinite(y)
        x, y = x[ok], y[ok]
        if len(x) >= 2 and np.ptp(x) > 0:
            slope, icpt = np.polyfit(x, y, 1)
            sw["fit_final_abs_d"] = {"slope": float(slope), "intercept": float(icpt),
                                     "corr": float(np.corrcoef(x, y)[0, 1])
                                     if np.ptp(y) > 0 else None}
    return out
