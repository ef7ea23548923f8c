"""Part 1: Monte Carlo over the unknown robot and the initial state, on the reference
integrator (CVODES, :mod:`._reference`), with a tolerance check of the completed runs and
the solver failures re-run at tighter tolerances."""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Sequence

import numpy as np

from runtime.control.controller import Controller
from runtime.sim.rollout import RolloutCase, Scheme
from runtime.studies.montecarlo import Sampling, sample_cases
from runtime.studies.robustness._ball import _curv_jet
from runtime.studies.robustness._reference import run_references
from runtime.studies.robustness._settings import SINE, Campaign

#: Tolerances (rtol, atol) of the tolerance check (ten times tighter than the default
#: 1e-10, 1e-12) and of the failures' re-run (a hundred times tighter).
TIGHT, TIGHTER = (1e-11, 1e-13), (1e-12, 1e-14)


class Group(enum.Enum):
    """Strata of the Monte Carlo; the domain strata sample the full initial-state box."""

    PAPER_IC = "paper_ic"  #: circle, the paper's q(0), sampled robot
    CIRCLE = "domain_circle"  #: circle, sampled q(0) and robot
    SINE = "domain_sine"  #: varying curvature, sampled q(0) (and s(0)) and robot


def mc_cases(c: Campaign) -> list[tuple[Group, RolloutCase]]:
    """The Monte Carlo cases, drawn by :func:`runtime.studies.montecarlo.sample_cases`."""
    base = RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=c.record_interval,
                             t_final=c.mc_t_final)
    R = base.controller.R
    box = Sampling(d0=(-0.8 * R, 0.8 * R), theta0=(-1.2, 1.2), beta0=(-1.2, 1.2))
    zero = dataclasses.replace(base, q0=(0.0, 0.0, 0.0, 0.0))
    out = [(Group.PAPER_IC, k) for k in sample_cases(c.n_paper_ic, seed=c.seed, base=base)]
    out += [(Group.CIRCLE, k) for k in sample_cases(c.n_domain, seed=c.seed + 1, base=zero,
                                                    sampling=box)]
    s0 = np.random.default_rng(c.seed + 3).uniform(0.0, SINE.wavelength, c.n_domain)
    sine = sample_cases(c.n_domain, seed=c.seed + 2,
                        base=dataclasses.replace(zero, path=SINE), sampling=box)
    out += [(Group.SINE, dataclasses.replace(k, q0=(float(s), *k.q0[1:])))
            for k, s in zip(sine, s0, strict=True)]
    return out


def _chi(cases: Sequence[RolloutCase], states: np.ndarray) -> np.ndarray:
    """The robust term's gain chi at one state per case (NaN where the law refuses it)."""
    if not cases:
        return np.zeros(0)
    ctrl = Controller(cases[0].controller)
    jets = np.array([_curv_jet(k.path, x[0]) for k, x in zip(cases, states, strict=True)])
    out = ctrl.batch(states[:, :4], states[:, 4:6], states[:, 6:10],
                     np.array([[k.v1_ref, 0.0] for k in cases]), jets, threads=1)
    chi = out.column("chi")
    return np.where(out.ok, chi, np.nan)


def _case_record(case: RolloutCase) -> dict:
    rb = case.robot
    return {"path": dataclasses.asdict(case.path), "l": rb.l, "r": rb.r, "m": rb.m, "I": rb.I,
            "b": 1 / rb.l, "c": 1 / rb.r, "q0": list(case.q0), "v0": list(case.v0),
            "est0": list(case.est0), "v1_ref": case.v1_ref, "dt": case.dt,
            "t_final": case.t_final}


def _diagnose_reference(rec: dict) -> None:
    """The reason of a reference run that is not in the ball."""
    if rec["status"] == "solver_failure":
        rec["reason"] = (f"not established: the reference integrator failed "
                         f"({rec['flag']}) at t = {rec['t_end']:.3g} s, chi = "
                         f"{rec['chi_last']:.3g}: {rec['exit']['message']}")
    elif not rec["stays_in_domain"]:
        rec["reason"] = f"left the domain: {rec['exit']['message']}"
    elif not rec["in_ball"]:
        rec["reason"] = (f"completed outside the ball: final |d| = {rec['final_abs_d']:.3g} m, "
                         f"|theta| = {rec['final_abs_theta']:.3g}, |u1 - v1*| = "
                         f"{rec['final_abs_u1_error']:.3g} m/s")
    else:
        rec["reason"] = ""


def monte_carlo(c: Campaign) -> dict:
    """Part 1 on the reference: every run recorded (never dropped), aggregates, the
    tolerance check, the failures at tighter tolerances."""
    cases = mc_cases(c)
    ks = [k for _, k in cases]
    recs = run_references(ks, c.ball, c.window, desc="monte carlo (reference)")
    chi0 = _chi(ks, np.array([k.x0 for k in ks]))
    runs = []
    for i, ((g, k), rec, x0) in enumerate(zip(cases, recs, chi0, strict=True)):
        rec["chi0"] = float(x0)
        _diagnose_reference(rec)
        runs.append({"index": i, "group": g.value, **_case_record(k), **rec})
    return {"runs": runs, "aggregate": _aggregate(runs),
            "tolerance_check": _tolerance_check(c, cases, runs),
            "refinement": _refine_reference(c, cases, runs)}


def _tolerance_check(c: Campaign, cases, runs) -> dict:
    """Completed runs re-run at tolerances ten times tighter: how much do they move?"""
    pick = _spread([r["index"] for r in runs if r["stays_in_domain"]], c.n_dt_check)
    recs = run_references([cases[i][1] for i in pick], c.ball, c.window,
                          desc="tolerance check", tolerances=TIGHT)
    rows = []
    for i, rec in zip(pick, recs, strict=True):
        a = runs[i]
        rows.append({"index": i, "group": a["group"], "stays_in_domain": rec["stays_in_domain"],
                     "in_ball": rec["in_ball"], "in_ball_at_default": a["in_ball"],
                     **{f"delta_{k}": abs(rec[k] - a[k]) if rec["stays_in_domain"] else None
                        for k in ("final_abs_d", "final_abs_theta", "final_abs_u1_error",
                                  "final_abs_v1_error", "time_to_ball")}})
    out = {"tolerances": list(TIGHT), "runs": rows}
    for k in ("final_abs_d", "final_abs_theta", "final_abs_u1_error", "final_abs_v1_error",
              "time_to_ball"):
        vals = [r[f"delta_{k}"] for r in rows if r[f"delta_{k}"] is not None
                and math.isfinite(r[f"delta_{k}"])]
        out[f"max_delta_{k}"] = max(vals) if vals else None
    out["status_changes"] = sum(1 for r in rows if not r["stays_in_domain"]
                                or r["in_ball"] != r["in_ball_at_default"])
    return out


def _refine_reference(c: Campaign, cases, runs) -> dict:
    """Solver failures re-run at tolerances a hundred times tighter: do they complete?"""
    pick = _spread([r["index"] for r in runs if r["status"] == "solver_failure"], c.n_refine)
    recs = run_references([cases[i][1] for i in pick], c.ball, c.window,
                          desc="failures, tight tolerances", tolerances=TIGHTER)
    rows = [{"index": i, "group": runs[i]["group"], "chi0": runs[i]["chi0"],
             "exit_at_default": runs[i]["exit"],
             "tight": {"status": r["status"], "flag": r["flag"], "t_end": r["t_end"],
                       "in_ball": r["in_ball"],
                       "final_abs_d": r.get("final_abs_d") if r["stays_in_domain"] else None}}
            for i, r in zip(pick, recs, strict=True)]
    return {"tolerances": list(TIGHTER), "runs": rows,
            "completed_tight": sum(r["tight"]["status"] == "completed" for r in rows),
            "in_ball_tight": sum(r["tight"]["in_ball"] for r in rows),
            "domain_error_tight": sum(r["tight"]["status"] == "domain_error" for r in rows)}


def _aggregate(runs: list[dict]) -> dict:
    out = {}
    for name in [None] + [g.value for g in Group]:
        sel = [r for r in runs if name is None or r["group"] == name]
        if not sel:
            continue
        ok = [r for r in sel if r["stays_in_domain"]]
        ball = [r for r in ok if r["in_ball"]]
        exits: dict[str, int] = {}
        for r in sel:
            if r["exit"]:
                exits[r["exit"]["reason"]] = exits.get(r["exit"]["reason"], 0) + 1
        agg = {"runs": len(sel), "stays_in_domain": len(ok), "in_ball": len(ball),
               "left_domain": sum(r.get("status") == "domain_error" for r in sel),
               "solver_failure": sum(r.get("status") == "solver_failure" for r in sel),
               "exits_by_reason": exits,
               "latest_exit_time": max((r["exit"]["time"] for r in sel if r["exit"]),
                                       default=None)}
        for key in ("final_abs_d", "final_abs_theta", "final_abs_u1_error",
                    "final_abs_v1_error", "time_to_ball"):
            vals = np.array([r[key] for r in ok], dtype=float)
            vals = vals[np.isfinite(vals)]
            agg[key] = ({"max": float(vals.max()), "median": float(np.median(vals))}
                        if vals.size else None)
        if ok:
            agg["worst_final_abs_d_run"] = max(ok, key=lambda r: r["final_abs_d"])["index"]
            agg["bhat_range"] = [min(r["bhat_range"][0] for r in ok),
                                 max(r["bhat_range"][1] for r in ok)]
            agg["chat_range"] = [min(r["chat_range"][0] for r in ok),
                                 max(r["chat_range"][1] for r in ok)]
            agg["peak_abs_tau_max"] = [max(r["peak_abs_tau"][i] for r in ok) for i in (0, 1)]
        chi = np.array([r["chi0"] for r in sel])
        for label, sub in (("in_domain", [r["chi0"] for r in ok]),
                           ("left", [r["chi0"] for r in sel if not r["stays_in_domain"]])):
            agg[f"chi0_{label}_range"] = [float(np.nanmin(sub)), float(np.nanmax(sub))] \
                if sub else None
        agg["chi0_median"] = float(np.median(chi))
        out["all" if name is None else name] = agg
    return out


def _spread(idx: list[int], n: int) -> list[int]:
    """``n`` indices spread evenly over ``idx``."""
    if len(idx) <= n:
        return idx
    return [idx[int(i)] for i in np.linspace(0, len(idx) - 1, n).round()]
