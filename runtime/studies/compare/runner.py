"""Every controller on every case and on the far starts: ``compare.json``, the tables, the figures.

``python -m runtime.studies.compare --out out/compare [--quick] [--processes N]
[--docs docs/comparison.md]`` (``make compare``).
The controllers are :func:`.registry.entries` (the derived laws as printed and tuned,
the peers at their committed tuning picks); the cases :func:`.cases.cases` and
:func:`.cases.far_start_cases`.  Runs in a pool of processes (default: the cores
available, at most 2), the MPC first since it takes longest.  Compute times are
measured inside each run (wall and thread CPU time around the controller call), so
the wall figures include whatever else the machine is doing; the CPU figures much
less so.

``compare.json``: ``rows`` (one per controller and scenario: the measures of
:func:`.metrics.row` plus ``family``, ``features``, ``tuned``, ``variant``,
``implementation``, ``setting``), ``far_starts`` (one per controller: ``controller``,
``family``, ``runs``, ``in_ball``, ``limit_respected``), ``far_start_runs`` (every far
start), ``controllers``, ``cases``, ``settings``.  :func:`reference` is the part the docs
are rendered from (``python -m docsgen refresh compare`` commits it as
``results/compare.json``); ``--docs`` renders the study's block of ``docs/comparison.md``
from the same part, exactly as ``make docs`` does.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import functools
import json
import multiprocessing
import os
import platform
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import casadi

from runtime.control.artifacts import manifest
from runtime.studies.compare import cases as cases_mod
from runtime.studies.compare import nmpc, registry
from runtime.studies.compare.cases import Case, cases, far_start_cases
from runtime.studies.compare.knowledge import BETA_MAX, Nominal
from runtime.studies.compare.loop import run_case
from runtime.studies.compare.lowlevel import LowLevelGains
from runtime.studies.compare.metrics import BALL, far_outcome, jsonable, row

#: Samples between two points of the traces kept for the figures (every 2 ms).
TRACE_EVERY = 2
#: The convergence check: these scenarios re-run by every controller with the plant's RK4
#: substep halved (8 per period instead of 4); the report gives the relative changes.
CHECK_SCENARIOS, CHECK_SUBSTEPS = ("circle_noise", "waypoints"), 8
CHECK_KEYS = ("d_rms_late", "d_max_late", "tau2_tv_late", "u1_error_max_late")
#: Keys of a row kept in the committed reference results.
REFERENCE_KEYS = ("controller", "scenario", "group", "family", "features", "tuned", "variant",
                  "implementation", "completed", "status", "reason", "d_rms_late",
                  "d_max_late", "theta_max_late", "u1_error_max_late", "u1_error_rms_late",
                  "settling_time", "peak_tau", "peak_tau_after_1s", "rms_tau_late",
                  "tau2_tv_late", "rate_hz", "step_us_median", "step_us_p99", "cpu_us_median",
                  "cpu_us_p99",
                  "d_max_after_event", "solve_cpu_ms_median", "solve_cpu_ms_p99",
                  "iterations_median", "iterations_max", "solves", "solve_failures",
                  "bhat_final", "est_final")


@functools.cache
def _entries() -> dict[str, registry.Entry]:
    return registry.entries()


def _describe(e: registry.Entry) -> dict:
    return {"family": e.family, "features": list(e.features), "tuned": e.tuned,
            "variant": e.variant, "implementation": e.implementation}


def _task(case: Case, controller: str) -> tuple[dict, dict]:
    e = _entries()[controller]
    run = run_case(case, e.make, name=controller)
    D = run.data
    trace = {k: D[k][::TRACE_EVERY].copy() for k in ("t", "d", "theta", "tau1", "tau2")}
    return {**row(case, run), **_describe(e), "setting": e.setting}, trace


def _far_task(case: Case, controller: str) -> dict:
    e = _entries()[controller]
    return far_outcome(case, run_case(case, e.make, name=controller, cpu_time=False))


def timer_overhead_us(n: int = 20000) -> float:
    """Median thread-CPU time [us] the timer pair of the loop reads around an empty call."""
    cpu = time.thread_time_ns
    samples = []
    for _ in range(n):
        c0 = cpu()
        c1 = cpu()
        samples.append(c1 - c0)
    return statistics.median(samples) / 1e3


def settings(quick: bool) -> dict:
    """What the runs share, for the report (knowledge, low-level gains, case constants)."""
    from runtime.control import ControllerParams
    from runtime.studies.compare import tuning
    nom = Nominal.from_params(ControllerParams.paper())
    return {
        "quick": quick, "Ts": 1e-3, "plant_substeps": 4, "ball": dataclasses.asdict(BALL),
        "noise_sigma": list(cases_mod.NOISE_SIGMA), "torque_limit": list(cases_mod.TORQUE_LIMIT),
        "steer_lag": cases_mod.STEER_LAG, "shift": [cases_mod.SHIFT_TIME, cases_mod.SHIFT_FACTOR],
        "far": {"runs_per_path": cases_mod.FAR_RUNS_PER_PATH, "t_final": cases_mod.FAR_T_FINAL,
                "torque_limit": list(cases_mod.FAR_TORQUE_LIMIT), "seed": cases_mod.FAR_SEED,
                "d0_over_R": cases_mod.FAR_D0, "angle0": cases_mod.FAR_ANGLE0,
                "speed": cases_mod.FAR_SPEED, "ball_window": cases_mod.FAR_BALL_WINDOW},
        "beta_max": BETA_MAX, "nominal": dataclasses.asdict(nom),
        "lowlevel": dataclasses.asdict(LowLevelGains.from_nominal(nom)),
        "nmpc": {"horizon": nmpc.HORIZON, "dt": nmpc.DT, "weights": nmpc.WEIGHTS,
                 "actuator_lags": list(nmpc.actuator_lags()), "ipopt": nmpc.IPOPT_OPTIONS},
        "tuning": tuning.settings(), "pending_derived": registry.pending(),
        "timer_overhead_us": timer_overhead_us(),
        "machine": {"python": platform.python_version(), "casadi": casadi.__version__,
                    "cpus": len(os.sched_getaffinity(0)), "processor": platform.processor(),
                    "load_average": list(os.getloadavg())},
    }


def _pool_run(fn, jobs, processes: int, log, label: str) -> list:
    """``fn(*job)`` for every job, in a pool; results in job order."""
    order = sorted(range(len(jobs)), key=lambda i: not jobs[i][1].startswith("nmpc"))
    results: dict[int, object] = {}
    if processes <= 1:
        for i in order:
            results[i] = fn(*jobs[i])
    else:
        ctx = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(processes, mp_context=ctx) as pool:
            futs = {pool.submit(fn, *jobs[i]): i for i in order}
            for n, f in enumerate(concurrent.futures.as_completed(futs), 1):
                results[futs[f]] = f.result()
                if n % max(1, len(jobs) // 20) == 0 or n == len(jobs):
                    log(f"  {label}: {n}/{len(jobs)}")
    return [results[i] for i in range(len(jobs))]


def run_all(case_list: Sequence[Case], names: Sequence[str], processes: int, log=print
            ) -> tuple[list, dict]:
    """Rows (table order: case, then controller) and traces by (case, controller)."""
    jobs = [(c, n) for c in case_list for n in names]
    res = _pool_run(_task, jobs, processes, log, "table")
    rows = [r[0] for r in res]
    traces = {(c.name, n): r[1] for (c, n), r in zip(jobs, res, strict=True)}
    return rows, traces


def run_far(far_list: Sequence[Case], names: Sequence[str], processes: int, log=print
            ) -> tuple[list, list]:
    """Every far start of every controller, and the per-controller tallies."""
    jobs = [(c, n) for n in names for c in far_list]
    runs = _pool_run(_far_task, jobs, processes, log, "far starts")
    return tally_far(names, runs), runs


def reusable_far(prev: dict, far_settings: dict, describe: dict[str, dict]) -> dict[str, list]:
    """The far-start runs of an earlier ``compare.json`` that this run may take over: per
    controller whose description and setting ``prev`` holds unchanged (for a derived law
    also the generated law: ``law_source``, the derive/ source hash of the manifest), if
    its far starts were the same cases (``settings["far"]`` equal).  Empty if the cases
    differ."""
    if prev.get("settings", {}).get("far") != far_settings:
        return {}
    out = {}
    for name, d in describe.items():
        p = prev.get("controllers", {}).get(name)
        if p is None or any(p.get(k) != d.get(k) for k in ("description", "setting",
                                                             "variant", "tuned",
                                                             "law_source")):
            continue
        runs = [r for r in prev.get("far_start_runs", []) if r["controller"] == name]
        if runs:
            out[name] = runs
    return out


def tally_far(names: Sequence[str], runs: list[dict]) -> list[dict]:
    """One far-start tally per controller of ``names`` from its runs."""
    entries = _entries()
    tallies = []
    for n in names:
        rs = [r for r in runs if r["controller"] == n]
        tallies.append({"controller": n, "family": entries[n].family, "tuned": entries[n].tuned,
                        "variant": entries[n].variant, "runs": len(rs),
                        "in_ball": sum(r["in_ball"] for r in rs),
                        "limit_respected": sum(r["limit_respected"] for r in rs),
                        "completed": sum(r["status"] == "completed" for r in rs)})
    return tallies


def substep_check(case_list: Sequence[Case], rows: list[dict], names: Sequence[str],
                  processes: int, log=print) -> dict:
    """:data:`CHECK_SCENARIOS` at :data:`CHECK_SUBSTEPS` substeps against the table's runs."""
    cs = [dataclasses.replace(c, substeps=CHECK_SUBSTEPS) for c in case_list
          if c.name in CHECK_SCENARIOS]
    if not cs:
        return {"runs": [], "max_rel_change": {}}
    fine, _ = run_all(cs, names, processes, log)
    base = {(r["scenario"], r["controller"]): r for r in rows}
    out = []
    for r in fine:
        a = base[(r["scenario"], r["controller"])]
        rel = {}
        for k in CHECK_KEYS:
            x, y = a.get(k), r.get(k)
            rel[k] = (abs(y - x) / abs(x) if x and y is not None else None)
        out.append({"scenario": r["scenario"], "controller": r["controller"],
                    "status": r["status"], "rel_change": rel})
    worst = {k: max((o["rel_change"][k] for o in out if o["rel_change"][k] is not None),
                    default=None) for k in CHECK_KEYS}
    return {"substeps": [case_list[0].substeps, CHECK_SUBSTEPS],
            "scenarios": list(CHECK_SCENARIOS), "runs": out, "max_rel_change": worst,
            "status_changes": sum(o["status"] != base[(o["scenario"], o["controller"])][
                "status"] for o in out)}


def reference(out: dict) -> dict:
    """The compact results the docs are rendered from (committed)."""
    rows = [{k: r.get(k) for k in REFERENCE_KEYS if k in r} for r in out["rows"]]
    return {"rows": rows, "far_starts": out["far_starts"], "far_reused": out.get("far_reused"),
            "controllers": out["controllers"],
            "cases": out["cases"], "settings": out["settings"], "tuning": out["tuning"],
            "substep_check": {k: v for k, v in out["substep_check"].items() if k != "runs"},
            "wall_s": out["wall_s"]}


def main(argv: Sequence[str] | None = None) -> int:
    from runtime.studies.compare import report

    ap = argparse.ArgumentParser(prog="python -m runtime.studies.compare",
                                 description="Derived laws and their peers on the same robots, "
                                             "paths, sensors and knowledge.")
    ap.add_argument("--out", type=Path, default=Path("out/compare"))
    ap.add_argument("--quick", action="store_true",
                    help="the nominal circle only (8 s) and 2 far starts per path (5 s)")
    ap.add_argument("--processes", type=int, default=min(2, len(os.sched_getaffinity(0))))
    ap.add_argument("--controllers", nargs="*", default=None, help="a subset (default: all)")
    ap.add_argument("--no-far", action="store_true", help="skip the far starts")
    ap.add_argument("--far-from", type=Path, default=None,
                    help="an earlier compare.json: take over its far-start runs of the "
                         "controllers it holds with the same description and setting, if "
                         "its far starts were the same cases (named in far_reused; make "
                         "compare never passes it)")
    ap.add_argument("--docs", type=Path, default=None,
                    help="render the generated block of this Markdown file "
                         "(docs/comparison.md) from the results")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    entries = _entries()
    names = args.controllers or list(entries)
    unknown = [n for n in names if n not in entries]
    if unknown:
        ap.error(f"--controllers: unknown {unknown}; known: {list(entries)}")
    case_list = cases(args.quick)
    far_list = [] if args.no_far else (far_start_cases(2, t_final=5.0) if args.quick
                                       else far_start_cases())
    log = lambda s: print(s, file=sys.stderr)  # noqa: E731
    log(f"compare: {len(case_list)} cases + {len(far_list)} far starts x {len(names)} "
        f"controllers on {args.processes} processes")
    rows, traces = run_all(case_list, names, args.processes, log)
    check = substep_check(case_list, rows, names, args.processes, log)
    law_source = manifest()["derive_source_sha256"]  # a derived law changes with derive/
    describe = {n: {**_describe(entries[n]), "description": entries[n].description,
                    "setting": entries[n].setting,
                    "law_source": law_source if entries[n].family == "derived" else None}
                for n in names}
    reused = {}
    if args.far_from is not None and far_list:
        reused = reusable_far(json.loads(args.far_from.read_text()),
                              settings(args.quick)["far"], describe)
        log(f"far starts taken over from {args.far_from}: {sorted(reused)}")
    fresh = [n for n in names if n not in reused]
    far_runs = (run_far(far_list, fresh, args.processes, log)[1]
                if far_list and fresh else [])
    far_runs = [r for n in names for r in (reused[n] if n in reused else
                                          [x for x in far_runs if x["controller"] == n])]
    far = tally_far(names, far_runs) if far_list else []
    args.out.mkdir(parents=True, exist_ok=True)
    figures = report.figures(case_list, rows, traces, args.out)
    tuning_json = (json.loads(registry.TUNING_JSON.read_text())
                   if registry.TUNING_JSON.exists() else {"controllers": {}})
    out = {"rows": rows, "far_starts": far, "far_start_runs": far_runs,
           "far_reused": ({"from": str(args.far_from), "controllers": sorted(reused)}
                          if reused else None),
           "controllers": describe,
           "cases": {c.name: c.description for c in case_list},
           "settings": settings(args.quick), "figures": figures, "substep_check": check,
           "tuning": {n: {k: r[k] for k in ("parameters", "pick", "pick_cost", "start_cost",
                                            "evaluated", "budget")}
                      for n, r in tuning_json["controllers"].items()},
           "wall_s": time.perf_counter() - t0}
    out = jsonable(out)
    (args.out / "compare.json").write_text(json.dumps(out, indent=1, allow_nan=False) + "\n")
    ref = reference(out)
    md = report.markdown(ref)
    (args.out / "compare.md").write_text(report.full_table(out["rows"]) + "\n\n" + md)
    if args.docs is not None:
        report.update_docs(args.docs, md)
    print(md)
    log(f"wrote {args.out}/compare.json, compare.md and {len(figures)} figures in "
        f"{out['wall_s']:.0f} s")
    return 0
