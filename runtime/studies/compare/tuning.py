"""The one tuning procedure of every controller (``make compare-tune``).

Same procedure and the same budget for every tunable controller of
:func:`.registry.tunables` (the peers and the derived laws alike), never per
scenario:

1. Low-level loops: pole placement on the nominal actuator models
   (:mod:`.lowlevel`), shared by every peer (not searched).
2. **Tuning case** (:func:`tuning_case`), none of the table's: curv = 0.1 sin(2 pi s /
   20 m) at 2.5 m/s, from d = 0.8 m, theta = -0.6 rad (an approach onto the path,
   then a varying curvature), 15 s at 1 kHz, with the comparison's sensor noise
   (another seed), run on each of the :data:`ROBOTS`: four robots inside the known box
   and away from its centre (the peers' nominal model) and from the table's robots.
3. **Cost** of a setting: the mean over the robots of

       J = RMS_late(d) + T_SPEED RMS_late(u1 - v1*)          (late error, t >= 7.5 s)
           + W_ALL RMS(d)                                    (the transient, whole run)
           + (RMS(tau1) + RMS(tau2)) / K_EFFORT              (effort, whole run)
           + TV_late(tau2) / K_SMOOTH                        (smoothness: steering torque
                                                              variation per second, late)

   (:data:`T_SPEED` ... :data:`K_SMOOTH`: 1 mm/s of late speed error, 1 N m of RMS
   torque and 10^3 N m/s of late steering-torque variation weigh as 1 mm of late RMS
   d; the whole run's RMS d a fiftieth of that: the late error is the main term, the
   others keep the pick from buying it with torque, chatter or a slow approach).  A
   run that does not complete (leaves the domain, is refused) makes the setting's cost
   +inf.
4. **Search**: a compass (pattern) search on the log of the parameters (Kolda, Lewis &
   Torczon 2003), from the controller's starting setting (the printed gains of a
   derived law, the designer's defaults of a peer): poll the 2n settings one step up
   and down in each parameter (initial step x2, clipped to the parameter's interval),
   move to the best if it improves, else halve the step; stop after :data:`BUDGET`
   evaluated settings (the same for every controller) or when the step falls below
   x2^(1/16).  The pick is the best evaluated setting.

``tuning.json`` (every evaluated setting with its cost terms, the pick, the search's
trace) is written to ``--out``; ``--commit`` also writes the committed
``runtime/studies/compare/tuning.json`` that the table reads
(:func:`.registry.committed_picks`).  A re-run reports, per controller, whether it
still picks the committed setting.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import math
import multiprocessing
import os
import sys
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from runtime.sim.plant import RobotParams
from runtime.sim.scenario import scenario_from_dict
from runtime.studies.compare import registry
from runtime.studies.compare.cases import NOISE_SIGMA, Case
from runtime.studies.compare.loop import run_case
from runtime.studies.compare.metrics import jsonable, late_tv
from runtime.studies.robustness import u1_error

#: Evaluated settings per controller (the same budget for each).
BUDGET = 30
#: Weights of the cost (module docstring).
T_SPEED, W_ALL, K_EFFORT, K_SMOOTH = 1.0, 0.02, 1e3, 1e6
#: Seed of the tuning runs' noise (the comparison's cases use 0).
TUNING_SEED = 1
#: Search: initial step (a factor), and the smallest step before it stops.
STEP0, STEP_MIN = 2.0, 2.0 ** (1 / 16)
#: The tuning robots: inside the known box, none at its centre (the peers' model), none
#: a robot of the table.
ROBOTS = (RobotParams(l=0.9, r=0.3, m=1.6, I=0.8, I_s=0.04),
          RobotParams(l=1.25, r=0.5, m=0.8, I=1.6, I_s=0.08),
          RobotParams(l=1.0, r=0.55, m=1.9, I=1.9, I_s=0.03),
          RobotParams(l=1.35, r=0.25, m=0.6, I=0.6, I_s=0.09))


def tuning_case(robot: RobotParams) -> Case:
    """``robot`` on the tuning path (module docstring)."""
    sc = scenario_from_dict({
        "name": "tuning",
        "path": {"type": "sinusoidal", "amplitude": 0.1, "wavelength": 20.0},
        "speed": {"v": 2.5},
        "initial": {"q": [0.0, 0.8, -0.6, 0.0]},
        "controller": {"preset": "paper"},
        "integration": {"t_final": 15.0}}).replace(robot=robot)
    return Case(f"tuning_l{robot.l:g}", sc, t_final=15.0, t_late=7.5, group="tuning",
                noise_sigma=NOISE_SIGMA, seed=TUNING_SEED)


def run_cost(name: str, setting: Mapping[str, float], robot: RobotParams) -> dict:
    """The cost terms of ``setting`` of controller ``name`` on one tuning robot."""
    t = registry.tunables()[name]
    case = tuning_case(robot)
    try:
        run = run_case(case, lambda know: t.build(know, dict(setting)), name=name,
                       cpu_time=False)
    except ValueError as exc:  # a setting the controller refuses to build
        return {"cost": math.inf, "status": "invalid", "reason": str(exc)}
    D = run.data
    late = D["t"] >= case.t_late
    u1e = u1_error(D["d"], D["theta"], D["v1"], D["curv"], D["v_ref"])
    rms = lambda x: float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan  # noqa: E731
    terms = {"rms_d_late": rms(D["d"][late]), "rms_u1_late": rms(u1e[late]),
             "rms_d": rms(D["d"]), "rms_tau1": rms(D["tau1"]), "rms_tau2": rms(D["tau2"]),
             "tv_tau2_late": late_tv(D["t"], D["tau2"], late)}
    ok = run.completed and late.any()
    J = (terms["rms_d_late"] + T_SPEED * terms["rms_u1_late"] + W_ALL * terms["rms_d"]
         + (terms["rms_tau1"] + terms["rms_tau2"]) / K_EFFORT
         + terms["tv_tau2_late"] / K_SMOOTH) if ok else math.inf
    return {"cost": J, **terms, "status": run.status, "reason": run.reason}


def _setting_cost(name: str, setting: dict, pool) -> dict:
    jobs = [(name, setting, robot) for robot in ROBOTS]
    res = (list(pool.map(run_cost, *zip(*jobs, strict=True))) if pool is not None
           else [run_cost(*j) for j in jobs])
    J = float(np.mean([r["cost"] for r in res]))
    return {"setting": setting, "cost": J if math.isfinite(J) else math.inf, "robots": res}


def _key(setting: Mapping[str, float]) -> tuple:
    return tuple(sorted((k, round(v, 12)) for k, v in setting.items()))


def compass_search(params, start: Mapping[str, float], evaluate, budget: int = BUDGET,
                   log=None) -> tuple[dict, dict, list]:
    """The compass search of the module docstring.

    ``params``: the :class:`~.registry.Param` of each searched parameter;
    ``evaluate(settings)``: the results (dicts with a ``cost``) of a list of settings,
    in order.  Returns ``(best, done, trace)``: the best result, every result by setting
    key, and one entry per poll."""
    bounds = {p.name: p for p in params}
    done: dict[tuple, dict] = {}
    trace = []

    def run(settings: list[dict]) -> None:
        new = []
        for st in settings:
            if _key(st) not in done and _key(st) not in map(_key, new):
                new.append(st)
        new = new[:budget - len(done)]
        for st, r in zip(new, evaluate(new) if new else [], strict=True):
            done[_key(st)] = {**r, "setting": dict(st)}

    x = dict(start)
    run([x])
    best = done[_key(x)]
    step = STEP0
    while len(done) < budget and step >= STEP_MIN:
        polls = []
        for p in params:
            for f in (step, 1 / step):
                v = float(round(min(max(x[p.name] * f, bounds[p.name].lo), bounds[p.name].hi),
                                12))
                if v != x[p.name]:
                    polls.append(dict(x, **{p.name: v}))
        run(polls)
        cands = [done[_key(st)] for st in polls if _key(st) in done]
        top = min(cands, key=lambda r: r["cost"], default=None)
        moved = top is not None and top["cost"] < best["cost"]
        if moved:
            best, x = top, dict(top["setting"])
        else:
            step = math.sqrt(step)
        trace.append({"evaluated": len(done), "step": step, "best": dict(best["setting"]),
                      "best_cost": best["cost"], "moved": moved})
        if log is not None:
            log(f"{len(done):2d}/{budget} evaluated, best J {best['cost']:.5g} at "
                f"{best['setting']} (step x{step:.3g})")
    return best, done, trace


def search(name: str, pool=None, budget: int = BUDGET, log=print) -> dict:
    """Tune controller ``name``: :func:`compass_search` on :func:`run_cost` over
    :data:`ROBOTS`."""
    t = registry.tunables()[name]

    def evaluate(settings: list[dict]) -> list[dict]:
        if pool is not None and len(settings) > 1:
            return [f.result() for f in [pool.submit(_setting_cost, name, st, None)
                                         for st in settings]]
        return [_setting_cost(name, st, pool) for st in settings]

    best, done, trace = compass_search(t.params, t.start, evaluate, budget,
                                       log=lambda m: log(f"  {name}: {m}"))
    committed = registry.committed_picks().get(name)
    return {"controller": name, "family": t.family, "variant": t.variant,
            "parameters": [dict(name=p.name, start=p.start, lo=p.lo, hi=p.hi)
                           for p in t.params],
            "budget": budget, "evaluated": len(done), "pick": dict(best["setting"]),
            "pick_cost": best["cost"], "start_cost": done[_key(t.start)]["cost"],
            "points": sorted(done.values(), key=lambda r: r["cost"]), "trace": trace,
            "committed": committed,
            "committed_is_pick": committed is not None and _key(committed) == _key(
                best["setting"])}


def settings() -> dict:
    return {"budget": BUDGET, "weights": {"T_SPEED": T_SPEED, "W_ALL": W_ALL,
                                          "K_EFFORT": K_EFFORT, "K_SMOOTH": K_SMOOTH},
            "step0": STEP0, "step_min": STEP_MIN, "seed": TUNING_SEED,
            "robots": [dict(l=r.l, r=r.r, m=r.m, I=r.I, I_s=r.I_s) for r in ROBOTS],
            "case": "curv = 0.1 sin(2 pi s / 20 m), 2.5 m/s, q(0) = (0, 0.8, -0.6, 0), 15 s, "
                    "late t >= 7.5 s, noise as the table's (seed 1)"}


def compact(report: dict) -> dict:
    """What is committed: per controller the pick, its cost, the start's, and every
    evaluated setting with its mean cost (not the per-robot terms)."""
    return {"settings": report["settings"], "controllers": {
        name: {k: r[k] for k in ("family", "variant", "parameters", "budget", "evaluated",
                                 "pick", "pick_cost", "start_cost")}
        | {"points": [{"setting": p["setting"], "cost": p["cost"]} for p in r["points"]]}
        for name, r in report["controllers"].items()}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m runtime.studies.compare.tuning",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/compare"))
    ap.add_argument("--processes", type=int, default=min(2, len(os.sched_getaffinity(0))))
    ap.add_argument("--only", nargs="*", default=None, help="tune only these controllers")
    ap.add_argument("--commit", action="store_true",
                    help=f"also write the committed picks ({registry.TUNING_JSON})")
    args = ap.parse_args(argv)
    names = args.only or list(registry.tunables())
    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")
    report = {"settings": settings(), "controllers": {}}
    with concurrent.futures.ProcessPoolExecutor(args.processes, mp_context=ctx) as pool:
        for name in names:
            report["controllers"][name] = search(name, pool,
                                                 log=lambda s: print(s, file=sys.stderr))
    report["wall_s"] = time.perf_counter() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tuning.json").write_text(json.dumps(jsonable(report), indent=1,
                                                     allow_nan=False) + "\n")
    for name, r in report["controllers"].items():
        same = ("still picks the committed setting" if r["committed_is_pick"] else
                "no committed setting" if r["committed"] is None else
                f"differs from the committed {r['committed']}")
        print(f"{name}: pick {r['pick']} (J {r['pick_cost']:.5g}, start {r['start_cost']:.5g},"
              f" {r['evaluated']} settings): {same}")
    if args.commit:
        old = (json.loads(registry.TUNING_JSON.read_text()) if registry.TUNING_JSON.exists()
               else {"controllers": {}})
        new = compact(jsonable(report))
        old["settings"] = new["settings"]
        old.setdefault("controllers", {}).update(new["controllers"])
        registry.TUNING_JSON.write_text(json.dumps(old, indent=1, allow_nan=False) + "\n")
        print(f"wrote {registry.TUNING_JSON}", file=sys.stderr)
    print(f"tuning: {len(names)} controllers in {report['wall_s']:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
