"""Robustness campaign (``make robustness``): where the paper's promise holds and where it ends.

``python -m runtime.robustness --out out/robustness [--quick]`` runs four parts and
writes ``report.json`` (a ``runs`` list, one entry per Monte Carlo run, plus the
sweeps), ``summary.md`` and PNG figures (:mod:`runtime.robustness_report`;
``docs/robustness.md`` explains them):

1. **Monte Carlo** over the unknown robot (l, r, m, I in the controller's bound
   ranges) and the initial state (|d(0)| <= 0.8 R, |theta(0)|, |beta(0)| <= 1.2
   rad), on the circle and on a varying-curvature path, in the compiled
   continuous rollout (:mod:`runtime.sim.rollout`, cases drawn with
   :func:`runtime.montecarlo.sample_cases`); a subset re-run at half the step,
   and sampled failures re-run with a resolved transient.
2. **Non-parametric sweeps** in the Python loop (:func:`runtime.sim.loop.simulate`):
   disturbance torques, friction, measurement noise, actuator saturation (the
   last two through :class:`runtime.sim.hooks.HookedController`, which wraps the
   compiled kernel), and the control period of a sampled-data controller; sampled
   Monte Carlo failures re-run with a torque limit.
3. **Design sweeps** (compiled rollout): the ball against delta2, |b - b0|,
   |c - c0|, delta1 and the true l.
4. **Long run**: 10 minutes on the circle, chunked rollouts.

The ball is :class:`Ball` on (d, theta, u1 - v1*): the law regulates
``u1 = v1 cos(theta) / (1 - curv d)``, not v1, so ``v1 - v1*`` is reported beside
it but not used to decide membership.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import enum
import json
import math
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import tqdm

from runtime import robustness_report as report
from runtime.control.controller import Controller
from runtime.control.params import ControllerParams
from runtime.sim.hooks import HookedController, Hooks
from runtime.montecarlo import Sampling, sample_cases
from runtime.sim.plant import RobotParams
from runtime.sim.rollout import (
    CompiledRollout,
    CurvatureFamily,
    RolloutCase,
    RolloutResult,
    Scheme,
    Workspace,
)
from runtime.sim.scenario import (
    Frame,
    Friction,
    InitialState,
    Mode,
    PathKind,
    PathSpec,
    Scenario,
    TorqueDisturbance,
)

#: The paper's circle (R = 5 m, ccw) and the varying-curvature path of the campaign:
#: curv = 0.15 sin(2 pi s / 15 m), so |curv| <= 0.15 < 1/R for the controller's R = 5 m
#: (the same tube as the circle; 1 - curv d >= 0.25 inside it).
CIRCLE = CurvatureFamily(k0=0.2)
SINE = CurvatureFamily(k0=0.0, a=0.15, wavelength=15.0)
#: Runge-Kutta 4's stability limit on the negative real axis (lambda dt < 2.785).
RK4_STABILITY = 2.785


# --- the ball --------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, kw_only=True)
class Ball:
    """Target set of the tracking errors: ``|d| <= d``, ``|theta| <= theta``,
    ``|u1 - v1*| <= u1``.

    The default (5 cm, 0.05 rad, 5 cm/s) is the paper scenario's steady-state
    error (|d| = 5.36 mm at |b - b0| = 0.14) scaled to the largest mismatch of the
    sampled robots (|b - b0| <= 0.34, x2.4: ~13 mm) with a further ~4x margin;
    theta and u1 - v1* settle far below it (1e-9 rad, 3e-8 m/s).
    """

    d: float = 0.05
    theta: float = 0.05
    u1: float = 0.05

    def __post_init__(self) -> None:
        for name in ("d", "theta", "u1"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v)
                                           and v > 0):
                raise ValueError(f"ball.{name}={v!r}: must be finite and > 0")

    def inside(self, d, theta, u1_err) -> np.ndarray:
        return ((np.abs(d) <= self.d) & (np.abs(theta) <= self.theta)
                & (np.abs(u1_err) <= self.u1))


def u1_error(d, theta, v1, curv, v1_ref):
    """``u1 - v1*`` with ``u1 = v1 cos(theta) / (1 - curv d)``, the speed along the path."""
    return np.asarray(v1) * np.cos(theta) / (1.0 - np.asarray(curv) * d) - v1_ref


def time_to_ball(t: np.ndarray, inside: np.ndarray) -> float:
    """First time after which ``inside`` holds to the end (NaN if it does not at the end)."""
    if len(inside) == 0 or not inside[-1]:
        return math.nan
    out = np.flatnonzero(~inside)
    return 0.0 if out.size == 0 else float(t[out[-1] + 1])


def _curv(path: CurvatureFamily, s):
    return path.k0 + path.a * np.sin(2 * math.pi * np.asarray(s) / path.wavelength)


def _curv_jet(path: CurvatureFamily, s: np.ndarray) -> np.ndarray:
    """``(curv, curv', curv'', curv''')`` at ``s`` (rows), the controller's path input."""
    w = 2 * math.pi / path.wavelength
    sn, cs = np.sin(w * s), np.cos(w * s)
    a = path.a
    return np.stack([path.k0 + a * sn, a * w * cs, -a * w**2 * sn, -a * w**3 * cs], axis=-1)


def error_metrics(t, d, theta, v1, u1e, v1_ref, ball: Ball, window: float) -> dict:
    """Final and late-window (``t >= t_end - window``) errors, time to the ball."""
    late = t >= t[-1] - window
    return {
        "final_abs_d": float(abs(d[-1])), "final_abs_theta": float(abs(theta[-1])),
        "final_abs_u1_error": float(abs(u1e[-1])),
        "final_abs_v1_error": float(abs(v1[-1] - v1_ref)),
        "late_max_abs_d": float(np.abs(d[late]).max()),
        "late_max_abs_theta": float(np.abs(theta[late]).max()),
        "late_max_abs_u1_error": float(np.abs(u1e[late]).max()),
        "late_max_abs_v1_error": float(np.abs(v1[late] - v1_ref).max()),
        "time_to_ball": time_to_ball(t, ball.inside(d, theta, u1e)),
    }


# --- campaign settings -----------------------------------------------------------------


class Effect(enum.StrEnum):
    """Non-parametric uncertainties of the Python-loop sweeps (part 2)."""

    DISTURBANCE = "disturbance"
    FRICTION = "friction"
    NOISE = "noise"
    NOISE_SINE = "noise_sine"  #: the noise sweep on the varying-curvature path
    SATURATION = "saturation"
    SAMPLING = "sampling"


#: Parameters of the design sweeps (part 3).
DESIGN_PARAMS = ("delta2", "b0", "c0", "delta1", "l")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Campaign:
    """Sizes of every part; :meth:`full` is ``make robustness``, :meth:`quick` the test's."""

    n_paper_ic: int  #: Monte Carlo runs from the paper's initial state (circle)
    n_domain: int  #: runs with sampled initial states, on each path
    mc_dt: float
    mc_t_final: float
    window: float  #: late window of the "steady-state" metrics [s]
    n_dt_check: int  #: completed runs re-run at dt/2
    n_refine: int  #: failed runs re-run at dt/2 and with a resolved transient
    refine_dt: float  #: step of the resolved transient
    refine_t1: float  #: length of the resolved transient [s]
    sweep_t_final: float
    saturation_t_final: float  #: longer: a low torque limit slows the transient down
    sweep_window: float
    sweep_Ts: float  #: controller period of the Python-loop sweeps
    sizes: dict  #: Effect -> sizes, in order of growing severity
    design: dict  #: name in DESIGN_PARAMS -> values
    design_t_final: float
    long_t_final: float
    long_chunk: float
    ball: Ball = Ball()
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("n_paper_ic", "n_domain", "n_dt_check", "n_refine", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name}={v!r}: must be an integer >= 0")
        for name in ("mc_dt", "mc_t_final", "window", "refine_dt", "refine_t1",
                     "sweep_t_final", "saturation_t_final", "sweep_window", "sweep_Ts",
                     "design_t_final",
                     "long_t_final", "long_chunk"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v)
                                           and v > 0):
                raise ValueError(f"{name}={v!r}: must be finite and > 0")
        if self.window > self.mc_t_final or self.sweep_window > self.sweep_t_final:
            raise ValueError("window, sweep_window: must not exceed mc_t_final, sweep_t_final")
        if self.long_chunk > self.long_t_final:
            raise ValueError(f"long_chunk={self.long_chunk!r}: must be <= long_t_final")
        object.__setattr__(self, "sizes", {_effect(k): list(v) for k, v in self.sizes.items()})
        for k in self.design:
            if k not in DESIGN_PARAMS:
                raise ValueError(f"design parameter {k!r}: must be one of {DESIGN_PARAMS}")
        if not isinstance(self.ball, Ball):
            raise ValueError(f"ball={self.ball!r}: must be a Ball")

    @classmethod
    def full(cls, seed: int = 0) -> Campaign:
        return cls(
            n_paper_ic=100, n_domain=200, mc_dt=4e-5, mc_t_final=20.0, window=5.0,
            n_dt_check=16, n_refine=24, refine_dt=4e-5 / 64, refine_t1=1.0,
            sweep_t_final=10.0, saturation_t_final=20.0, sweep_window=5.0, sweep_Ts=2e-5,
            sizes={
                "disturbance": [0, 0.1, 0.3, 1, 3, 10, 15, 20, 30, 100, 300],
                "friction": [0, 0.1, 0.3, 1, 3, 5, 7, 10, 30, 100],
                "noise": [0, 0.01, 0.03, 0.1, 0.3, 1, 2, 3, 10],
                "noise_sine": [0, 0.01, 0.03, 0.1, 0.3, 1, 2, 3, 10],
                "saturation": [math.inf, 1000, 300, 100, 30, 10, 3, 1, 0.3, 0.2, 0.1],
                "sampling": [2e-5, 3e-5, 4e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 1.25e-3,
                             1.5e-3, 1.75e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2],
            },
            design={"delta2": [0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0],
                    "b0": [0.72, 0.769, 0.82, 0.87, 0.91, 0.97, 1.07, 1.17, 1.24],
                    "c0": [1.7, 2.0, 2.25, 2.5, 3.0, 3.5, 4.0, 4.5, 4.9],
                    "delta1": [0.03, 0.1, 0.3, 1.0],
                    "l": [0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4]},
            design_t_final=20.0, long_t_final=600.0, long_chunk=10.0, seed=seed)

    @classmethod
    def quick(cls, seed: int = 0) -> Campaign:
        return cls(
            n_paper_ic=4, n_domain=4, mc_dt=4e-5, mc_t_final=3.0, window=1.0,
            n_dt_check=2, n_refine=2, refine_dt=4e-5 / 8, refine_t1=0.05,
            sweep_t_final=2.0, saturation_t_final=2.0, sweep_window=1.0, sweep_Ts=2e-5,
            sizes={"disturbance": [0, 10], "friction": [0, 10], "noise": [0, 1],
                   "noise_sine": [0, 1], "saturation": [math.inf, 10],
                   "sampling": [2e-5, 1e-3, 1e-2]},
            design={"delta2": [0.1, 0.5], "b0": [0.769, 0.91], "c0": [2.0, 2.5],
                    "delta1": [0.1, 1.0], "l": [1.0, 1.3]},
            design_t_final=3.0, long_t_final=20.0, long_chunk=5.0, seed=seed)


# --- part 1: Monte Carlo ----------------------------------------------------------------


class Group(enum.Enum):
    """Strata of the Monte Carlo; the domain strata sample the full initial-state box."""

    PAPER_IC = "paper_ic"  #: circle, the paper's q(0), sampled robot
    CIRCLE = "domain_circle"  #: circle, sampled q(0) and robot
    SINE = "domain_sine"  #: varying curvature, sampled q(0) (and s(0)) and robot


def mc_cases(c: Campaign) -> list[tuple[Group, RolloutCase]]:
    """The Monte Carlo cases, drawn by :func:`runtime.montecarlo.sample_cases`."""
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
    out = ctrl.batch(states[:, :4], states[:, 4:6], states[:, 6:8],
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
    rest = runner.run(dataclasses.replace(case, q0=x[:4], v0=x[4:6], est0=x[6:8],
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


# --- part 2: non-parametric uncertainty in the Python loop --------------------------------


#: Noise standard deviations at size 1: (s, d, theta, beta, v1, v2) in m, m, rad,
#: rad, m/s, rad/s, a sensor's order of magnitude (1 cm, 0.01 rad) on every channel.
NOISE_UNIT = (0.01, 0.01, 0.01, 0.01, 0.01, 0.01)
#: Sensor period of the noise (the noise is redrawn every 1 ms, held in between).
NOISE_PERIOD = 1e-3
#: Torque limit [N m] of the Python-loop re-run of sampled Monte Carlo failures: a
#: generous actuator (the paper scenario's transient asks for 681 N m, its steady state
#: for < 0.01 N m).
SATURATED_RERUN_LIMIT = 100.0
#: Frequencies [Hz] and phases of the disturbance's sinusoidal parts.
DIST_FREQ, DIST_PHASE = (0.5, 1.3), (0.0, 1.0)

SWEEP_UNITS = {
    Effect.DISTURBANCE: "bound A of each component: A/2 + (A/2) sin(2 pi f t + phi) "
                        "[N | N m]",
    Effect.FRICTION: "coulomb = viscous = F on both channels [N, N s/m | N m, N m s/rad]",
    Effect.NOISE: "k: noise sigma = k x (1 cm, 1 cm, 0.01 rad, 0.01 rad, 1 cm/s, 0.01 rad/s)",
    Effect.NOISE_SINE: "k, as noise, on the varying-curvature path",
    Effect.SATURATION: "torque limit L: |tau_i| <= L [N m] (unlimited: none)",
    Effect.SAMPLING: "control period Ts [s] (zero-order hold; plant RK4 at <= 20 us)",
}


def _effect(value) -> Effect:
    try:
        return Effect(value)
    except ValueError:
        raise ValueError(f"effect={value!r}: must be one of {[e.value for e in Effect]}"
                         ) from None


def sweep_scenario(effect: Effect, size, c: Campaign):
    """The paper's scenario (path frame, controller every ``c.sweep_Ts``) with one effect.

    Returns ``(scenario, hooks or None)``.
    """
    effect = _effect(effect)
    Ts, dt = c.sweep_Ts, c.sweep_Ts
    if effect is Effect.SAMPLING:
        Ts = float(size)
        dt = Ts / max(1, math.ceil(Ts / 2e-5 - 1e-9))
    T = c.saturation_t_final if effect is Effect.SATURATION else c.sweep_t_final
    sc = Scenario.paper(t_final=T, frame=Frame.PATH)
    sc = sc.replace(integration={"dt": dt, "mode": Mode.SAMPLED, "Ts": Ts,
                                 "record_interval": Ts * max(1, round(1e-3 / Ts))})
    hooks = None
    if effect is Effect.DISTURBANCE and size:
        sc = sc.replace(disturbance=TorqueDisturbance(
            bias=(size / 2, size / 2), amplitude=(size / 2, size / 2), frequency=DIST_FREQ,
            phase=DIST_PHASE))
    elif effect is Effect.FRICTION and size:
        sc = sc.replace(friction=Friction(coulomb=(size, size), viscous=(size, size),
                                          limit=(1e12, 1e12)))
    elif effect in (Effect.NOISE, Effect.NOISE_SINE):
        if effect is Effect.NOISE_SINE:
            sc = sc.replace(name="sine", path=PathSpec(PathKind.SINUSOIDAL, {
                "amplitude": SINE.a, "wavelength": SINE.wavelength}))
        if size:
            hooks = Hooks(noise_sigma=tuple(size * u for u in NOISE_UNIT),
                          noise_hold=max(1, round(NOISE_PERIOD / Ts)), seed=c.seed)
    elif effect is Effect.SATURATION and math.isfinite(size):
        hooks = Hooks(torque_limit=float(size))
    return sc, hooks


def sweep_point(effect: Effect, size, c: Campaign) -> dict:
    """One run of a sweep (a top-level function: it runs in a worker process)."""
    sc, hooks = sweep_scenario(effect, size, c)
    return {"effect": effect.value, "size": size if math.isfinite(size) else "unlimited",
            **simulate_point(sc, hooks, c)}


def saturated_rerun(run: dict, limit: float, c: Campaign) -> dict:
    """A Monte Carlo run (its record) in the Python loop with ``|tau_i| <= limit``:
    the controller every ``c.sweep_Ts``, ``c.sweep_t_final`` s."""
    path = CurvatureFamily(**run["path"])
    spec = (PathSpec(PathKind.CIRCLE, {"radius": 1 / path.k0}) if path.a == 0 else
            PathSpec(PathKind.SINUSOIDAL, {"amplitude": path.a, "wavelength": path.wavelength}))
    sc = Scenario.paper(t_final=c.sweep_t_final, frame=Frame.PATH).replace(
        name=f"run{run['index']}", path=spec,
        initial=InitialState(q=run["q0"], v=run["v0"], bhat=run["est0"][0],
                             chat=run["est0"][1]),
        robot=RobotParams(l=run["l"], r=run["r"], m=run["m"], I=run["I"]),
        integration={"dt": c.sweep_Ts, "mode": Mode.SAMPLED, "Ts": c.sweep_Ts,
                     "record_interval": c.sweep_Ts * max(1, round(1e-3 / c.sweep_Ts))})
    rec = simulate_point(sc, Hooks(torque_limit=limit), c)
    rec.pop("series")
    return {"index": run["index"], "torque_limit": limit, **rec}


def simulate_point(sc, hooks: Hooks | None, c: Campaign) -> dict:
    """Run a scenario in the Python loop (with hooks) and summarize it."""
    from runtime.sim.loop import simulate

    ctrl = None if hooks is None else HookedController(sc.controller, sc.h, hooks=hooks)
    t0 = time.perf_counter()
    res = simulate(sc, controller=ctrl)
    t, d, th, v1 = res.t, res["d"], res["theta"], res["v1"]
    v1_ref = sc.speed(0.0)[0]
    u1e = u1_error(d, th, v1, res["curv"], v1_ref)
    rec = {"status": res.status.value, "reason": res.reason,
           "stays_in_domain": res.status.ok, "t_end": float(t[-1]),
           "wall_s": time.perf_counter() - t0, "Ts": sc.integration.Ts,
           "dt": sc.integration.dt}
    rec.update(error_metrics(t, d, th, v1, u1e, v1_ref, c.ball, c.sweep_window))
    ext = res.metadata["extrema"]
    rec["peak_abs_tau"] = [max(abs(v) for v in ext[k]) for k in ("tau1", "tau2")]
    late = t >= t[-1] - c.sweep_window
    rec["late_peak_abs_tau"] = [float(np.abs(res[k][late]).max()) for k in ("tau1", "tau2")]
    rec["bhat_range"], rec["chat_range"] = ext["bhat"], ext["chat"]
    rec["in_ball"] = bool(res.status.ok and rec["late_max_abs_d"] <= c.ball.d
                          and rec["late_max_abs_theta"] <= c.ball.theta
                          and rec["late_max_abs_u1_error"] <= c.ball.u1)
    if hooks is not None and hooks.torque_limit is not None:
        k = ctrl.kernels[-1]
        rec["saturated_fraction"] = k.saturated_calls / max(1, k.calls)
        rec["peak_demand"] = k.peak_demand
    keep = np.unique(np.linspace(0, len(t) - 1, min(len(t), 1000)).astype(int))
    rec["series"] = {"t": t[keep].tolist(), "abs_d": np.abs(d[keep]).tolist(),
                     "abs_u1_error": np.abs(u1e[keep]).tolist()}
    return rec


def _lost_at(points: list[dict]) -> dict:
    """First sizes (in order of growing severity) out of the ball / out of the domain."""
    out_ball = next((p["size"] for p in points if not p["in_ball"]), None)
    out_dom = next((p["size"] for p in points if not p["stays_in_domain"]), None)
    last_in = None
    for p in points:
        if not p["in_ball"]:
            break
        last_in = p["size"]
    return {"last_size_in_ball": last_in, "first_size_out_of_ball": out_ball,
            "first_size_leaving_domain": out_dom}


# --- part 3: the ball against the design parameters (compiled rollout) -----------------


def design_cases(c: Campaign) -> list[tuple[str, float, RolloutCase]]:
    base = RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=c.mc_dt, t_final=c.design_t_final)
    out = []
    for name, values in c.design.items():
        for v in values:
            ctrl, case = base.controller, base
            if name == "delta2":
                # The boundary layer's rate grows like 1/delta2: scale the step with it
                # (20 us at the paper's 0.1, lambda dt ~ 1.2; 40 us from 0.2 on).
                dt = min(c.mc_dt, c.mc_dt / 2 * v / 0.1)
                case = dataclasses.replace(base, dt=dt, controller=dataclasses.replace(
                    ctrl, delta2=v))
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
    recs = run_rollouts([k for _, _, k in items], c.ball, c.window, desc="design sweeps")
    out: dict[str, dict] = {}
    for (name, v, k), rec in zip(items, recs, strict=True):
        rec.pop("_last_ok")
        b, cc = 1 / k.robot.l, 1 / k.robot.r
        point = {"value": v, "abs_b_minus_b0": abs(b - k.controller.b0),
                 "abs_c_minus_c0": abs(cc - k.controller.c0), "dt": k.dt,
                 "t_final": k.t_final, **{key: rec[key] for key in (
                     "stays_in_domain", "in_ball", "final_abs_d", "final_abs_theta",
                     "final_abs_u1_error", "final_abs_v1_error", "late_max_abs_d",
                     "late_max_abs_u1_error", "late_max_abs_v1_error", "time_to_ball",
                     "bhat_range", "chat_range", "peak_abs_tau")}}
        out.setdefault(name, {"points": []})["points"].append(point)
    for name, sw in out.items():
        x = np.array([p["abs_b_minus_b0"] if name in ("b0", "l") else
                      p["abs_c_minus_c0"] if name == "c0" else p["value"]
                      for p in sw["points"]])
        y = np.array([p["final_abs_d"] for p in sw["points"]])
        sw["x"] = {"b0": "|b - b0|", "l": "|b - b0|", "c0": "|c - c0|"}.get(name, name)
        if len(x) >= 2 and np.ptp(x) > 0:
            slope, icpt = np.polyfit(x, y, 1)
            sw["fit_final_abs_d"] = {"slope": float(slope), "intercept": float(icpt),
                                     "corr": float(np.corrcoef(x, y)[0, 1])
                                     if np.ptp(y) > 0 else None}
    return out


# --- part 4: the long run ---------------------------------------------------------------


def long_run(c: Campaign) -> dict:
    """The paper's scenario for ``c.long_t_final`` s, in chunked rollouts (one core).

    A chunk restarts the rollout from the previous chunk's last state: the loop is
    autonomous (constant v1*, path by s), so chunking does not change a step.
    """
    runner, ws = CompiledRollout(), Workspace()
    case = RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=c.mc_dt, t_final=c.long_chunk)
    (bl, bu), (cl, cu) = case.controller.estimate_bounds
    n_chunks = round(c.long_t_final / c.long_chunk)
    x = case.x0
    chunks, trace = [], []
    t0 = time.perf_counter()
    every = max(1, round(0.01 / c.mc_dt))
    status = "completed"
    for i in tqdm.tqdm(range(n_chunks), desc="long run", unit="chunk", leave=False):
        k = dataclasses.replace(case, q0=x[:4], v0=x[4:6], est0=x[6:8])
        res = runner.run(k, workspace=ws)
        xs, t = res.state, i * c.long_chunk + res.t
        d, th, v1 = xs[:, 1], xs[:, 2], xs[:, 4]
        u1e = u1_error(d, th, v1, CIRCLE.k0, case.v1_ref)
        chunks.append({"t0": i * c.long_chunk, "max_abs_d": float(np.abs(d).max()),
                       "max_abs_theta": float(np.abs(th).max()),
                       "max_abs_u1_error": float(np.abs(u1e).max()),
                       "max_abs_v1_error": float(np.abs(v1 - case.v1_ref).max()),
                       "bhat": [float(xs[:, 6].min()), float(xs[:, 6].max())],
                       "chat": [float(xs[:, 7].min()), float(xs[:, 7].max())],
                       "peak_abs_tau": np.abs(res.tau).max(axis=0).tolist(),
                       "finite": bool(np.isfinite(xs).all() and np.isfinite(res.tau).all())})
        trace.append(np.column_stack([t, d, th, u1e, xs[:, 6], xs[:, 7]])[::every])
        x = xs[-1].copy()
        if not res.completed:
            status = str(res.exit)
            break
    wall = time.perf_counter() - t0
    per_min = max(1, round(60 / c.long_chunk))

    def window(sel: list[dict]) -> dict:
        return {key: max(ch[key] for ch in sel) for key in
                ("max_abs_d", "max_abs_theta", "max_abs_u1_error", "max_abs_v1_error")}

    # The first minute without the transient: the chunks after the first 10 s.
    skip = max(1, round(10 / c.long_chunk)) if len(chunks) > per_min else 1
    first = chunks[skip:per_min] or chunks[:1]
    last = chunks[-max(1, min(per_min, len(chunks) - skip)):]
    est_b = [min(ch["bhat"][0] for ch in chunks), max(ch["bhat"][1] for ch in chunks)]
    est_c = [min(ch["chat"][0] for ch in chunks), max(ch["chat"][1] for ch in chunks)]
    tr = np.concatenate(trace)
    return {
        "t_final": c.long_t_final, "dt": c.mc_dt, "steps": int(round(c.long_t_final / c.mc_dt)),
        "chunk": c.long_chunk, "status": status, "wall_s": wall,
        "all_finite": all(ch["finite"] for ch in chunks),
        "first_minute_after_transient": {"from": chunks[skip]["t0"] if len(chunks) > skip
                                         else 0.0, **window(first)},
        "last_minute": {"from": last[0]["t0"], **window(last)},
        "bhat_range": est_b, "chat_range": est_c,
        "bhat_interval": [bl, bu], "chat_interval": [cl, cu],
        "estimates_in_intervals": bool(bl <= est_b[0] and est_b[1] <= bu and cl <= est_c[0]
                                       and est_c[1] <= cu),
        "final": {"d": float(x[1]), "theta": float(x[2]), "bhat": float(x[6]),
                  "chat": float(x[7])},
        "chunks": chunks,
        "_trace": tr,
    }


# --- report ----------------------------------------------------------------------------


def _clean(obj):
    """JSON-safe: NaN and inf as None, numpy scalars as Python numbers."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def _pool_task(kind: str, args: tuple, c: Campaign):
    """Worker-process entry of the process pool (sweep points, re-runs, the long run)."""
    if kind == "long":
        return long_run(c)
    if kind == "saturated":
        return saturated_rerun(*args, c)
    return sweep_point(*args, c)


def run_campaign(c: Campaign, out: Path, *, log: Callable[[str], None] = print) -> dict:
    """Run every part, write ``report.json``, ``summary.md`` and the figures; return the report."""
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    workers = len(os.sched_getaffinity(0))
    log(f"[1/4] Monte Carlo: {c.n_paper_ic + 2 * c.n_domain} runs, dt = {c.mc_dt:g} s, "
        f"{c.mc_t_final:g} s each, on {workers} threads")
    mc = monte_carlo(c)
    a = mc["aggregate"]["all"]
    log(f"      {a['runs']} runs: {a['stays_in_domain']} in the domain, {a['in_ball']} in the "
        f"ball ({time.perf_counter() - t_start:.0f} s)")
    log(f"[2/4] design sweeps: {sum(len(v) for v in c.design.values())} rollouts")
    design = design_sweeps(c)
    n_sweep = sum(len(v) for v in c.sizes.values())
    log(f"[3/4] non-parametric sweeps ({n_sweep} Python-loop runs, {c.sweep_t_final:g} s each), "
        f"{len(mc['refinement']['runs'])} failures re-run with |tau| <= "
        f"{SATURATED_RERUN_LIMIT:g} N m, and [4/4] the {c.long_t_final:g} s long run, on "
        f"{workers} processes")
    ctx = multiprocessing.get_context("spawn")
    refine = mc["refinement"]
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        long_fut = pool.submit(_pool_task, "long", (), c)
        futs = {pool.submit(_pool_task, "saturated", (mc["runs"][row["index"]],
                                                      SATURATED_RERUN_LIMIT), c): ("", i)
                for i, row in enumerate(refine["runs"])}
        futs.update({pool.submit(_pool_task, "sweep", (eff, size), c): (eff, i)
                     for eff, sizes in c.sizes.items() for i, size in enumerate(sizes)})
        pts: dict[str, list] = {eff: [None] * len(s) for eff, s in c.sizes.items()}
        for f in tqdm.tqdm(concurrent.futures.as_completed(futs), total=len(futs),
                           desc="sweeps", unit="run", leave=False):
            eff, i = futs[f]
            if eff:
                pts[eff][i] = f.result()
            else:
                refine["runs"][i]["saturated"] = f.result()
        lr = long_fut.result()
    refine["saturated_limit"] = SATURATED_RERUN_LIMIT
    refine["survive_saturated"] = sum(r["saturated"]["stays_in_domain"] for r in refine["runs"])
    refine["in_ball_saturated"] = sum(r["saturated"]["in_ball"] for r in refine["runs"])
    sweeps = {eff: {"units": SWEEP_UNITS[eff], "points": p, "lost": _lost_at(p)}
              for eff, p in pts.items()}
    trace = lr.pop("_trace")
    ball = dataclasses.asdict(c.ball)
    figures = report.mc_figures(mc["runs"], ball, out)
    figures += [report.sweep_figure(eff, sw["points"], sw["units"], ball, out)
                for eff, sw in sweeps.items()]
    figures += [report.design_figure(design, out), report.long_run_figure(lr, trace, out)]
    for sw in sweeps.values():  # the time series are in the figures, not the report
        for p in sw["points"]:
            p.pop("series")
    rep = {
        "settings": {**{k: v for k, v in dataclasses.asdict(c).items() if k != "ball"},
                     "ball": dataclasses.asdict(c.ball),
                     "paths": {"circle": dataclasses.asdict(CIRCLE),
                               "sine": dataclasses.asdict(SINE)},
                     "controller": dataclasses.asdict(ControllerParams.paper()) | {
                         "lambda_form": ControllerParams.paper().lambda_form.name},
                     "robot_I_s": RobotParams.paper().I_s,
                     "noise_unit": NOISE_UNIT, "noise_period": NOISE_PERIOD,
                     "disturbance_frequency": DIST_FREQ, "disturbance_phase": DIST_PHASE},
        "runs": mc["runs"],
        "monte_carlo": {k: mc[k] for k in ("aggregate", "dt_check", "refinement")},
        "sweeps": sweeps, "design": design, "long_run": lr, "figures": figures,
        "wall_s": time.perf_counter() - t_start,
    }
    rep = _clean(rep)
    (out / "report.json").write_text(json.dumps(rep, indent=1) + "\n")
    rep["monte_carlo"]["runs"] = rep["runs"]
    (out / "summary.md").write_text(report.summary_markdown(rep) + "\n")
    del rep["monte_carlo"]["runs"]
    return rep


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m runtime.robustness",
        description="Robustness campaign: Monte Carlo over the unknown robot and initial "
                    "state, non-parametric sweeps, design sweeps, a 10-minute run.")
    ap.add_argument("--out", type=Path, default=Path("out/robustness"))
    ap.add_argument("--quick", action="store_true", help="a small campaign (the test's)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    c = Campaign.quick(args.seed) if args.quick else Campaign.full(args.seed)
    rep = run_campaign(c, args.out)
    print(report.summary_markdown(rep | {"monte_carlo": rep["monte_carlo"]
                                         | {"runs": rep["runs"]}}))
    print(f"wrote {args.out}/report.json, summary.md and {len(rep['figures'])} figures in "
          f"{rep['wall_s']:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
