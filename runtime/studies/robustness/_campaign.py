"""The whole campaign: every part, the process pool, ``report.json``/``summary.md``, the CLI."""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import tqdm

from runtime.control.params import ControllerParams, LawVariant
from runtime.sim.plant import RobotParams
from runtime.studies._json import clean
from runtime.studies.robustness import report
from runtime.studies.robustness._design import design_sweeps
from runtime.studies.robustness._long_run import long_run
from runtime.studies.robustness._monte_carlo import monte_carlo
from runtime.studies.robustness._settings import CIRCLE, SINE, Campaign
from runtime.studies.robustness._sweeps import (
    DIST_FREQ,
    DIST_PHASE,
    NOISE_PERIOD,
    NOISE_UNIT,
    SATURATED_RERUN_LIMIT,
    SWEEP_INTEGRATION,
    SWEEP_UNITS,
    _lost_at,
    saturated_rerun,
    sweep_point,
)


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
    log(f"[1/4] Monte Carlo: {c.n_paper_ic + 2 * c.n_domain} runs on the reference "
        f"integrator, {c.mc_t_final:g} s each, on {workers} processes")
    mc = monte_carlo(c)
    a = mc["aggregate"]["all"]
    log(f"      {a['runs']} runs: {a['stays_in_domain']} completed, {a['in_ball']} in the "
        f"ball, {a['left_domain']} left the domain, {a['solver_failure']} solver failures "
        f"({time.perf_counter() - t_start:.0f} s)")
    log(f"[2/4] design sweeps: {sum(len(v) for v in c.design.values())} rollouts")
    design = design_sweeps(c)
    n_sweep = sum(len(v) for v in c.sizes.values())
    log(f"[3/4] non-parametric sweeps ({n_sweep} runs, {c.sweep_t_final:g} s each), "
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
    sweeps = {eff: {"units": SWEEP_UNITS[eff], "integration": SWEEP_INTEGRATION[eff],
                    "points": p, "lost": _lost_at(p)} for eff, p in pts.items()}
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
                     "ball": dataclasses.asdict(c.ball), "cpus": workers,
                     "load_average": list(os.getloadavg()),
                     "paths": {"circle": dataclasses.asdict(CIRCLE),
                               "sine": dataclasses.asdict(SINE)},
                     "controller": dataclasses.asdict(ControllerParams.paper().with_variant(
                         LawVariant.PAPER)) | {
                         "lambda_form": ControllerParams.paper().lambda_form.name},
                     "robot_I_s": RobotParams.paper().I_s,
                     "noise_unit": NOISE_UNIT, "noise_period": NOISE_PERIOD,
                     "disturbance_frequency": DIST_FREQ, "disturbance_phase": DIST_PHASE},
        "runs": mc["runs"],
        "monte_carlo": {k: mc[k] for k in ("aggregate", "tolerance_check", "refinement")},
        "sweeps": sweeps, "design": design, "long_run": lr, "figures": figures,
        "wall_s": time.perf_counter() - t_start,
    }
    rep = clean(rep)
    (out / "report.json").write_text(json.dumps(rep, indent=1) + "\n")
    rep["monte_carlo"]["runs"] = rep["runs"]
    (out / "summary.md").write_text(report.summary_markdown(rep) + "\n")
    del rep["monte_carlo"]["runs"]
    return rep


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m runtime.studies.robustness",
        description="Robustness campaign: Monte Carlo over the unknown robot and initial "
                    "state, non-parametric sweeps, design sweeps, a 10-minute run.")
    ap.add_argument("--out", type=Path, default=Path("out/robustness"))
    ap.add_argument("--quick", action="store_true", help="a small campaign (the test's)")
    ap.add_argument("--seed", type=int, default=None,
                    help="seed of the sampled cases (default: 0, the quick campaign's 1)")
    ap.add_argument("--docs", type=Path, default=None,
                    help="render the generated block of this file (docs/robustness.md)")
    args = ap.parse_args(argv)
    kw = {} if args.seed is None else {"seed": args.seed}
    c = Campaign.quick(**kw) if args.quick else Campaign.full(**kw)
    rep = run_campaign(c, args.out)
    if args.docs is not None:
        report.update_docs(args.docs, report.docs_markdown(report.compact(rep)))
    print(report.summary_markdown(rep | {"monte_carlo": rep["monte_carlo"]
                                         | {"runs": rep["runs"]}}))
    print(f"wrote {args.out}/report.json, summary.md and {len(rep['figures'])} figures in "
          f"{rep['wall_s']:.0f} s", file=sys.stderr)
    return 0
