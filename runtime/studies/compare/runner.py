"""Every controller on every case, side by side: ``compare.json``, the table, the figures.

``python -m runtime.studies.compare --out out/compare [--quick] [--processes N]``
(``make compare``).  Runs in a pool of processes (default: the cores available,
at most 2), the MPC runs first since they take longest.  Compute times are
measured inside each run (``time.perf_counter_ns`` around the controller call),
so they include whatever else the machine is doing.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import multiprocessing
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import casadi

from runtime.control import LawVariant
from runtime.studies.compare import nmpc, pure_pursuit, stanley
from runtime.studies.compare.cases import NOISE_SIGMA, TORQUE_LIMIT, Case, cases
from runtime.studies.compare.knowledge import BETA_MAX, Knowledge, Nominal
from runtime.studies.compare.loop import run_case
from runtime.studies.compare.lowlevel import LowLevelGains
from runtime.studies.compare.metrics import BALL, jsonable, row
from runtime.studies.compare.paper_law import PaperLaw
from runtime.studies.compare.tracker import Tracker

#: The controllers, in table order: name -> (factory, one-line description).
CONTROLLERS: dict[str, tuple[Callable[[Knowledge], Tracker], str]] = {
    "paper_sampled": (lambda k: PaperLaw(k, LawVariant.SAMPLED),
                      "the paper's law, sampled-data robust term (LawVariant.SAMPLED), 1 kHz"),
    "paper_zoh": (lambda k: PaperLaw(k, LawVariant.PAPER),
                  "the paper's law as printed (LawVariant.PAPER), zero-order hold at 1 kHz"),
    "nmpc": (nmpc.NMPC, "nonlinear MPC (CasADi + IPOPT) at 20 Hz, low-level PI/PD at 1 kHz"),
    "pure_pursuit": (pure_pursuit.PurePursuit, "pure pursuit + low-level PI/PD, 1 kHz"),
    "stanley": (stanley.Stanley, "Stanley (front axle) + low-level PI/PD, 1 kHz"),
}
#: Samples between two points of the traces kept for the figures (every 2 ms).
TRACE_EVERY = 2


def _task(case: Case, controller: str) -> tuple[dict, dict]:
    run = run_case(case, CONTROLLERS[controller][0])
    D = run.data
    trace = {k: D[k][::TRACE_EVERY].copy() for k in ("t", "d", "theta", "tau1", "tau2")}
    return row(case, run), trace


def settings() -> dict:
    """What the runs share, for the report (the peers' knowledge and gains)."""
    from runtime.control import ControllerParams
    nom = Nominal.from_params(ControllerParams.paper())
    return {
        "Ts": 1e-3, "plant_substeps": 4, "ball": dataclasses.asdict(BALL),
        "noise_sigma": list(NOISE_SIGMA), "torque_limit": list(TORQUE_LIMIT),
        "beta_max": BETA_MAX, "nominal": dataclasses.asdict(nom),
        "lowlevel": dataclasses.asdict(LowLevelGains.from_nominal(nom)),
        "pure_pursuit": {"k_ld": pure_pursuit.K_LD, "L0": pure_pursuit.L0},
        "stanley": {"k": stanley.K, "k_soft": stanley.K_SOFT},
        "nmpc": {"horizon": nmpc.HORIZON, "dt": nmpc.DT, "weights": nmpc.WEIGHTS,
                 "actuator_lags": list(nmpc.actuator_lags()), "ipopt": nmpc.IPOPT_OPTIONS},
        "controllers": {k: v[1] for k, v in CONTROLLERS.items()},
        "machine": {"python": platform.python_version(), "casadi": casadi.__version__,
                    "cpus": len(os.sched_getaffinity(0)), "processor": platform.processor()},
    }


def run_all(case_list: Sequence[Case], processes: int, log=print) -> tuple[list, dict]:
    """Rows (table order: case, then :data:`CONTROLLERS`) and traces by (case, controller)."""
    jobs = [(c, name) for c in case_list for name in CONTROLLERS]
    order = sorted(range(len(jobs)), key=lambda i: jobs[i][1] != "nmpc")
    results: dict[int, tuple[dict, dict]] = {}
    if processes <= 1:
        for i in order:
            results[i] = _task(*jobs[i])
    else:
        ctx = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(processes, mp_context=ctx) as pool:
            futs = {pool.submit(_task, *jobs[i]): i for i in order}
            for n, f in enumerate(concurrent.futures.as_completed(futs), 1):
                i = futs[f]
                results[i] = f.result()
                r = results[i][0]
                log(f"  [{n:3d}/{len(jobs)}] {r['scenario']:28s} {r['controller']:14s} "
                    f"{r['status']}")
    rows = [results[i][0] for i in range(len(jobs))]
    traces = {(jobs[i][0].name, jobs[i][1]): results[i][1] for i in range(len(jobs))}
    return rows, traces


def main(argv: Sequence[str] | None = None) -> int:
    from runtime.studies.compare import report

    ap = argparse.ArgumentParser(prog="python -m runtime.studies.compare",
                                 description="The paper's law against pure pursuit, Stanley "
                                             "and NMPC on the same robot, paths and sensors.")
    ap.add_argument("--out", type=Path, default=Path("out/compare"))
    ap.add_argument("--quick", action="store_true", help="the nominal circle only, 8 s")
    ap.add_argument("--processes", type=int, default=min(2, len(os.sched_getaffinity(0))))
    ap.add_argument("--docs", type=Path, default=None,
                    help="also write the generated tables into this Markdown file's marked "
                         "block (docs/comparison.md)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    case_list = cases(args.quick)
    print(f"compare: {len(case_list)} cases x {len(CONTROLLERS)} controllers on "
          f"{args.processes} processes", file=sys.stderr)
    rows, traces = run_all(case_list, args.processes,
                           log=lambda s: print(s, file=sys.stderr))
    args.out.mkdir(parents=True, exist_ok=True)
    figures = report.figures(case_list, rows, traces, args.out)
    out = {"rows": rows, "cases": {c.name: c.description for c in case_list},
           "settings": settings(), "figures": figures,
           "wall_s": time.perf_counter() - t0}
    out = jsonable(out)
    (args.out / "compare.json").write_text(json.dumps(out, indent=1, allow_nan=False) + "\n")
    md = report.markdown(out)
    (args.out / "compare.md").write_text(md)
    if args.docs is not None:
        report.update_docs(args.docs, md)
    print(md)
    print(f"wrote {args.out}/compare.json, compare.md and {len(figures)} figures in "
          f"{out['wall_s']:.0f} s", file=sys.stderr)
    return 0


