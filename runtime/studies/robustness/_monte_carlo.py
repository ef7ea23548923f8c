"""Part 1: Monte Carlo over the unknown robot and the initial state (compiled rollout),
with the dt/2 check and the re-runs of failures with a resolved transient."""

from __future__ import annotations

import concurrent.futures
import dataclasses
import enum
import math
import os
import threading
from collections.abc import Sequence

import numpy as np
import tqdm

from runtime.control.controller import Controller
from runtime.sim.rollout import CompiledRollout, RolloutCase, RolloutResult, Scheme, Workspace
from runtime.studies.montecarlo import Sampling, sample_cases
from runtime.studies.robustness._ball import Ball, _curv, _curv_jet, error_metrics, u1_error
from runtime.studies.robustness._settings import RK4_STABILITY, SINE, Campaign


class Group(enum.Enum):
    """Strata of the Monte Carlo; the domain strata sample the full initial-state box."""

    PAPER_IC = "paper_ic"  #: circle, the paper's q(0), sampled robot
    CIRCLE = "domain_circle"  #: circle, sampled q(0) and robot
    SINE = "domain_sine"  #: varying curvature, sampled q(0) (and s(0)) and robot


def mc_cases(c: Campaign) -> list[tuple[Group, RolloutCase]]:
    """The Monte Carlo cases, drawn by :func:`runtime.studies.montecarlo.sample_cases`."""
    base = RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=c.mc_dt, t_final=c.mc_t_final)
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


def _stiffness(case: RolloutCase, chi: float) -> float:
    """``lambda dt`` of the robust term's boundary layer on the steering channel."""
    k = case.controller
    return (k.Kp[1][1] + chi**2 / k.delta2) / case.robot.I_s * case.dt


def summarize_rollout(res: RolloutResult, ball: Ball, window: float) -> dict:
    """Per-run record of a rollout: errors, estimates, torques, exit."""
    case, x, t = res.case, res.state, res.t
    d, th, v1 = x[:, 1], x[:, 2], x[:, 4]
    u1e = u1_error(d, th, v1, _curv(case.path, x[:, 0]), case.v1_ref)
    out = error_metrics(t, d, th, v1, u1e, case.v1_ref, ball, window)
    tau = np.abs(res.tau) if len(res.tau) else np.zeros((1, 2))
    late = t[:-1] >= t[-1] - window
    out.update(
        stays_in_domain=res.completed, t_end=float(t[-1]), steps=len(t) - 1,
        exit=None if res.exit is None else {
            "reason": res.exit.reason, "condition": res.exit.condition,
            "time": res.exit.time, "message": str(res.exit)},
        bhat_range=[float(x[:, 6].min()), float(x[:, 6].max())],
        chat_range=[float(x[:, 7].min()), float(x[:, 7].max())],
        peak_abs_tau=[float(tau[:, 0].max()), float(tau[:, 1].max())],
        late_peak_abs_tau=[float(tau[late, 0].max()), float(tau[late, 1].max())]
        if late.any() and res.completed else None,
        finite=bool(np.isfinite(x).all() and np.isfinite(res.tau).all()))
    out["in_ball"] = bool(res.completed and not math.isnan(out["time_to_ball"]))
    return out


def _case_record(case: RolloutCase) -> dict:
    rb = case.robot
    return {"path": dataclasses.asdict(case.path), "l": rb.l, "r": rb.r, "m": rb.m, "I": rb.I,
            "b": 1 / rb.l, "c": 1 / rb.r, "q0": list(case.q0), "v0": list(case.v0),
            "est0": list(case.est0), "v1_ref": case.v1_ref, "dt": case.dt,
            "t_final": case.t_final}


_LOCAL = threading.local()


def _run_one(runner: CompiledRollout, case: RolloutCase, ball: Ball, window: float) -> dict:
    if not hasattr(_LOCAL, "ws"):
        _LOCAL.ws = Workspace()
    res = runner.run(case, workspace=_LOCAL.ws)
    rec = summarize_rollout(res, ball, window)
    # The state before the exit (the last one the law accepted) for the chi diagnosis.
    rec["_last_ok"] = res.state[max(0, len(res.t) - 2)].copy()
    return rec


def run_rollouts(cases: Sequence[RolloutCase], ball: Ball, window: float, *,
                 desc: str, workers: int | None = None) -> list[dict]:
    """Run cases on the compiled rollout over the cores; records in case order."""
    runner = CompiledRollout()
    n = workers or len(os.sched_getaffinity(0))
    with concurrent.futures.ThreadPoolExecutor(n) as pool, \
            tqdm.tqdm(total=len(cases), desc=desc, unit="run", leave=False) as bar:
        futs = {pool.submit(_run_one, runner, k, ball, window): i for i, k in enumerate(cases)}
        out: list[dict | None] = [None] * len(cases)
        for f in concurrent.futures.as_completed(futs):
            out[futs[f]] = f.result()
            bar.update()
    return out  # type: ignore[return-value]


def _diagnose(rec: dict, case: RolloutCase, chi_last: float) -> None:
    """Reason of a failed run, with whether the step resolved the robust term before it."""
    lam_dt = _stiffness(case, chi_last) if math.isfinite(chi_last) else math.nan
    rec["chi_last_accepted"] = chi_last
    rec["lambda_dt_last_accepted"] = lam_dt
    if not rec["stays_in_domain"]:
        res = ("resolution unknown" if math.isnan(lam_dt) else
               "under-resolved" if lam_dt > RK4_STABILITY else "resolved")
        rec["reason"] = (f"{rec['exit']['message']}; step {res} before the exit "
                         f"(chi = {chi_last:.3g}, lambda dt = {lam_dt:.3g}, RK4 needs < "
                         f"{RK4_STABILITY})")
    elif not rec["in_ball"]:
        rec["reason"] = (f"completed outside the ball: final |d| = {rec['final_abs_d']:.3g} m, "
                         f"|theta| = {rec['final_abs_theta']:.3g}, |u1 - v1*| = "
                         f"{rec['final_abs_u1_error']:.3g} m/s")
    else:
        rec["reason"] = ""


def monte_carlo(c: Campaign) -> dict:
    """Part 1: every run recorded (never dropped), aggregates, dt check, refinement."""
    cases = mc_cases(c)
    ks = [k for _, k in cases]
    recs = run_rollouts(ks, c.ball, c.window, desc="monte carlo")
    chi0 = _chi(ks, np.array([k.x0 for k in ks]))
    chi_last = _chi(ks, np.array([r.pop("_last_ok") for r in recs]))
    runs = []
    for i, ((g, k), rec, x0, xl) in enumerate(zip(cases, recs, chi0, chi_last, strict=True)):
        _diagnose(rec, k, float(xl))
        runs.append({"index": i, "group": g.value, **_case_record(k), "chi0": float(x0), **rec})
    return {"runs": runs, "aggregate": _aggregate(runs),
            "dt_check": _dt_check(c, cases, runs), "refinement": _refine(c, cases, runs)}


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
               "left_domain": len(sel) - len(ok), "exits_by_reason": exits,
               "under_resolved_exits": sum(1 for r in sel if not r["stays_in_domain"]
                                           and "under-resolved" in r["reason"]),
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


def _dt_check(c: Campaign, cases, runs) -> dict:
    """Completed runs re-run at dt/2: how much do their final errors move?"""
    pick = _spread([r["index"] for r in runs if r["stays_in_domain"]], c.n_dt_check)
    half = [dataclasses.replace(cases[i][1], dt=c.mc_dt / 2) for i in pick]
    recs = run_rollouts(half, c.ball, c.window, desc="dt/2 check")
    rows = []
    for i, rec in zip(pick, recs, strict=True):
        a = runs[i]
        rows.append({"index": i, "group": a["group"], "stays_in_domain": rec["stays_in_domain"],
                     "in_ball": rec["in_ball"], "in_ball_at_dt": a["in_ball"],
                     **{f"delta_{k}": abs(rec[k] - a[k]) for k in
                        ("final_abs_d", "final_abs_theta", "final_abs_u1_error",
                         "final_abs_v1_error")},
                     "delta_time_to_ball": abs(rec["time_to_ball"] - a["time_to_ball"])})
    out = {"dt": c.mc_dt, "dt_half": c.mc_dt / 2, "runs": rows}
    for k in ("final_abs_d", "final_abs_theta", "final_abs_u1_error", "final_abs_v1_error",
              "time_to_ball"):
        vals = [r[f"delta_{k}"] for r in rows if math.isfinite(r[f"delta_{k}"])]
        out[f"max_delta_{k}"] = max(vals) if vals else None
    out["status_changes"] = sum(1 for r in rows if not r["stays_in_domain"]
                                or r["in_ball"] != r["in_ball_at_dt"])
    return out


def _two_phase(runner: CompiledRollout, case: RolloutCase, fine_dt: float, t1: float,
               ball: Ball, window: float) -> dict:
    """The transient [0, t1] at ``fine_dt``, then the rest at the case's step."""
    n1 = max(1, round(t1 / fine_dt))
    first = runner.run(dataclasses.replace(case, dt=fine_dt, t_final=n1 * fine_dt))
    if not first.completed:
        rec = summarize_rollout(first, ball, window)
        rec["phase"] = "transient"
        return rec
    x = first.state[-1]
    rest = runner.run(dataclasses.replace(case, q0=x[:4], v0=x[4:6], est0=x[6:10],
                                          t_final=case.t_final - n1 * fine_dt))
    # Stitch the two for the metrics: the fine phase decimated to the coarse step.
    k = max(1, round(case.dt / fine_dt))
    t = np.concatenate([first.t[:-1:k], n1 * fine_dt + rest.t])
    xs = np.concatenate([first.state[:-1:k], rest.state])
    tau = np.concatenate([first.tau[::k], rest.tau])
    stitched = RolloutResult(case=case, t=t, state=xs, tau=tau, margins=rest.margins,
                             diag=None, exit=rest.exit)
    rec = summarize_rollout(stitched, ball, window)
    rec["peak_abs_tau"] = np.maximum(np.abs(first.tau).max(axis=0),
                                     rec["peak_abs_tau"]).tolist()
    if rec["exit"]:
        rec["exit"]["time"] += n1 * fine_dt
    rec["phase"] = "after transient"
    return rec


def _refine(c: Campaign, cases, runs) -> dict:
    """Failed runs at dt/2, and with the transient resolved: is the failure the step's?"""
    pick = _spread([r["index"] for r in runs if not r["stays_in_domain"]], c.n_refine)
    half = run_rollouts([dataclasses.replace(cases[i][1], dt=c.mc_dt / 2) for i in pick],
                        c.ball, c.window, desc="failures at dt/2")
    runner = CompiledRollout()
    n = len(os.sched_getaffinity(0))
    with concurrent.futures.ThreadPoolExecutor(n) as pool:
        futs = [pool.submit(_two_phase, runner, cases[i][1], c.refine_dt, c.refine_t1,
                            c.ball, c.window) for i in pick]
        resolved = [f.result() for f in tqdm.tqdm(futs, desc="failures resolved",
                                                  leave=False)]
    rows = []
    for i, h, r in zip(pick, half, resolved, strict=True):
        rows.append({"index": i, "group": runs[i]["group"], "chi0": runs[i]["chi0"],
                     "exit_at_dt": runs[i]["exit"],
                     "at_dt_half": {"stays_in_domain": h["stays_in_domain"],
                                    "in_ball": h["in_ball"], "exit": h["exit"]},
                     "resolved": {"stays_in_domain": r["stays_in_domain"],
                                  "in_ball": r["in_ball"], "exit": r["exit"],
                                  "phase": r["phase"], "final_abs_d": r["final_abs_d"],
                                  "time_to_ball": r["time_to_ball"],
                                  "peak_abs_tau": r["peak_abs_tau"]}})
    return {"dt_half": c.mc_dt / 2, "fine_dt": c.refine_dt, "t1": c.refine_t1, "runs": rows,
            "survive_at_dt_half": sum(r["at_dt_half"]["stays_in_domain"] for r in rows),
            "survive_resolved": sum(r["resolved"]["stays_in_domain"] for r in rows),
            "in_ball_resolved": sum(r["resolved"]["in_ball"] for r in rows)}
