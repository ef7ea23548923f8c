"""Re-measure a committed result: ``python -m docsgen refresh NAME ...`` (then ``make docs``).

Each producer writes ``results/NAME.json``: a small JSON with the figures the docs
quote, what produced them (command, settings), the machine's load for timings, and
for every figure that depends on a step or tolerance the same figure one refinement
further (``converged``), so that a page can say by how much it moved.

Producers that run a simulation do it here (seconds to a minute); the long studies
(``make compare``, ``make bench``, ``make c-check``) are run by their make target, and
their producer copies the small part of the study's JSON the docs read.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


def _load() -> dict:
    one, five, fifteen = os.getloadavg()
    return {"load_average_1min": round(one, 2), "cpus": os.cpu_count()}


def _git() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _window_max(res, name: str, lo: float, hi: float = np.inf) -> float:
    t = res.t
    m = (t >= lo) & (t <= hi)
    return float(np.max(np.abs(res[name][m])))


def _on_bound(res, name: str, bound: float) -> list[float] | None:
    on = np.flatnonzero(res[name] <= bound * (1 + 1e-12))
    return [float(res.t[on[0]]), float(res.t[on[-1]])] if on.size else None


def _section_v_figures(res) -> dict:
    s, f = res.summary(), res.final()
    pk = res.metadata["peaks"]
    d = np.abs(res["d"])
    outside = np.flatnonzero(d >= 0.01)
    return {
        "final": {"d_mm": 1e3 * f["d"], "theta": f["theta"], "beta": f["beta"],
                  "v1_error_mm_s": 1e3 * f["v1_error"], "bhat": f["bhat"], "chat": f["chat"]},
        "bhat": s["bhat"], "chat": s["chat"],
        "peak": {name: {"abs": max(abs(pk[name]["max"]), abs(pk[name]["min"])),
                        "t_ms": 1e3 * (pk[name]["t_max"] if abs(pk[name]["max"])
                                       >= abs(pk[name]["min"]) else pk[name]["t_min"]),
                        "min": pk[name]["min"], "t_min_ms": 1e3 * pk[name]["t_min"],
                        "max": pk[name]["max"], "t_max_ms": 1e3 * pk[name]["t_max"]}
                 for name in ("tau1", "tau2")},
        "tau_avg_max_abs": s["tau_avg_max_abs"],
        # max |tau| over windows of the run, on the output grid
        "window_0_2_to_0_7_s": {n: _window_max(res, n, 0.2, 0.7) for n in ("tau1", "tau2")},
        "after_2_s": {n: _window_max(res, n, 2.0) for n in ("tau1", "tau2")},
        "d_below_1cm_from_s": float(res.t[outside[-1] + 1]) if outside.size else 0.0,
        # when an estimate sits on the lower bound of its interval (the projection acts)
        "at_lower_bound_s": {n: _on_bound(res, n, s[n]["interval"][0]) for n in ("bhat", "chat")},
        "work": {k: res.metadata["integrator"][k]
                 for k in ("steps", "rhs_evaluations", "jacobian_evaluations")},
    }


def section_v() -> dict:
    """``make sim``: Section V on the reference integrator, checked one decade tighter and
    on a 0.1 ms output grid; the wall time of ``make sim`` itself (median of 3)."""
    from runtime.sim.loop import simulate
    from runtime.sim.scenario import Scenario

    base = Scenario.paper()
    res = simulate(base)
    out = {"scenario": "Scenario.paper() (make sim)",
           "integrator": {k: res.metadata["integrator"][k] for k in ("name", "rtol", "atol")},
           **_section_v_figures(res)}
    tight = simulate(base.replace(integration=dict(rtol=1e-11, atol=1e-13,
                                                   record_interval=1e-4)))
    out["converged"] = {"rtol": 1e-11, "atol": 1e-13, "record_interval": 1e-4,
                        **_section_v_figures(tight)}
    # The torques of the transient have kinks (an estimate reaching its bound): their
    # window maxima on the 1 ms grid are below the true ones; 10 us grids, 0.7 s.
    fine = {}
    for grid in (1e-5, 5e-6):
        run = simulate(base.replace(integration=dict(t_final=0.7, dt=grid, record_interval=grid)))
        fine[f"{grid:g}"] = {n: _window_max(run, n, 0.2, 0.7) for n in ("tau1", "tau2")}
    out["window_0_2_to_0_7_s_fine"] = fine
    walls = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(3):
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "runtime.sim", "paper", "--out", tmp,
                                   "--no-progress"], check=True, capture_output=True, cwd=ROOT,
                                  text=True)
            walls.append(time.perf_counter() - t0)
            timing = json.loads((Path(tmp) / "summary.json").read_text())["timing"]
    # What `make sim` prints first (the path and the run line; the rest names the folder)
    stdout = [line.replace(tmp, "out/paper") for line in proc.stdout.splitlines()]
    out["make_sim"] = {"wall_s_median": statistics.median(walls), "last_run_timing": timing,
                       "stdout": stdout, **_load()}
    return out


def _late(t, d, th, tau) -> dict:
    from runtime.sim.loop._diagnostics import TRANSIENT_BALL

    e = np.maximum(np.abs(d), np.abs(th))
    t_tr = 1.5 * t[np.argmax(e <= TRANSIENT_BALL)] if np.any(e <= TRANSIENT_BALL) else t[-1]
    late = t >= t_tr
    return {"transient_end_s": float(t_tr),
            "d_max_late_mm": 1e3 * float(np.max(np.abs(d[late]))),
            "d_rms_late_mm": 1e3 * float(np.sqrt(np.mean(d[late] ** 2))),
            "tau_max_late": [float(np.max(np.abs(x[late[:len(x)]]))) for x in tau]}


def follow_track() -> dict:
    """``examples/follow_track.py``: a lap of the CSV track on the reference (default and
    one decade tighter) and on the compiled RK4 rollout at 40, 20 and 10 us."""
    from runtime.sim import load_scenario, paths, simulate
    from runtime.sim.rollout import CompiledRollout, RolloutCase

    sc = load_scenario(ROOT / "scenarios" / "csv_lap.toml")
    info = sc.path.describe()
    rows = []
    for rtol, atol in ((1e-10, 1e-12), (1e-11, 1e-13)):
        t0 = time.perf_counter()
        res = simulate(sc.replace(integration=dict(rtol=rtol, atol=atol)))
        wall = time.perf_counter() - t0
        s = res.summary()
        rows.append({"integrator": "cvodes", "rtol": rtol, "status": res.status.value,
                     "steps": res.metadata["integrator"]["steps"], "wall_s": wall,
                     "peak_tau": s["tau_max_abs"],
                     **_late(res.t, res["d"], res["theta"], (res["tau1"], res["tau2"]))})
    runner = CompiledRollout()
    for dt in (4e-5, 2e-5, 1e-5):
        case_sc = sc.replace(integration=dict(solver="rk4", dt=dt, record_interval=None,
                                              t_final=round(sc.integration.t_final / dt) * dt))
        t0 = time.perf_counter()
        res = runner.run(RolloutCase.from_scenario(case_sc))
        wall = time.perf_counter() - t0
        tau = (res["tau1"], res["tau2"])
        rows.append({"integrator": "rk4 (compiled rollout)", "dt_us": dt * 1e6,
                     "status": "completed" if res.completed else str(res.exit),
                     "steps": len(res.t) - 1, "wall_s": wall,
                     "peak_tau": [float(np.max(np.abs(x))) for x in tau],
                     **_late(res.t, res["d"], res["theta"], tau)})
    # docs/tracks.md's example of a refused fit: the test track scaled to 12 m, 1 cm noise
    try:
        paths.SplinePath(paths.sample_track(600, 12.0, seed=7, noise=0.01), closed=True,
                         smoothing=1.0, min_radius=0.1)
        refusal = "accepted"
    except ValueError as exc:
        refusal = f"path: {exc}"
    return {"scenario": "scenarios/csv_lap.toml (examples/follow_track.py)",
            "refusal_example": {"call": "SplinePath(sample_track(600, 12.0, seed=7, "
                                        "noise=0.01), closed=True, smoothing=1.0, "
                                        "min_radius=0.1)", "message": [refusal]},
            "path": {k: info[k] for k in ("points", "length", "R", "closed", "closed_why",
                                           "fit_deviation_max", "fit_deviation_rms",
                                           "deviation_limit")},
            "t_final": sc.integration.t_final, "rows": rows, **_load()}


def _sampled_figures(res, t_late: float = 5.0) -> dict:
    t = res.t
    late = t >= t_late
    tau2 = res["tau2"][late]
    return {"status": res.status.value,
            "tau2_late_min": float(np.min(tau2)), "tau2_late_max": float(np.max(tau2)),
            "tau1_late_max_abs": float(np.max(np.abs(res["tau1"][late]))),
            "tau2_late_tv_per_s": float(np.sum(np.abs(np.diff(tau2))) / (t[-1] - t_late)),
            "d_late_max_mm": 1e3 * float(np.max(np.abs(res["d"][late]))),
            "v1_error_late_max_mm_s": 1e3 * float(np.max(np.abs(res.v1_error[late]))),
            "peak_tau": res.summary()["tau_max_abs"]}


def sampled_1khz() -> dict:
    """``scenarios/circle_sampled_1khz.toml`` with the default law and the paper's: the
    figures after 5 s, and the same at half the plant step (the plant's integration)."""
    from runtime.sim import load_scenario, simulate

    sc = load_scenario(ROOT / "scenarios" / "circle_sampled_1khz.toml")
    out = {"scenario": "scenarios/circle_sampled_1khz.toml", "late_from_s": 5.0,
           "Ts": sc.integration.Ts, "dt": sc.integration.dt, "laws": {}}
    for variant in ("sampled", "paper"):
        run = sc.replace(controller=sc.controller.with_variant(variant))
        fine = run.replace(integration=dict(dt=sc.integration.dt / 2))
        out["laws"][variant] = {**_sampled_figures(simulate(run)),
                                "half_dt": _sampled_figures(simulate(fine))}
    return out


RK4_STEPS = (1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 4e-5, 2e-5, 1e-5)


def _rk4_steps(rate: float) -> list[dict]:
    """Section V on the compiled RK4 rollout (continuous scheme, path frame) at
    :data:`RK4_STEPS`; ``lambda dt`` with the reference's stiffness estimate ``rate``."""
    from runtime.sim.rollout import CompiledRollout, RolloutCase, Scheme

    runner, rows = CompiledRollout(), []
    for dt in RK4_STEPS:
        res = runner.run(RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=dt, t_final=20.0))
        x, t = res.state, res.t
        late = t[:-1] >= 5.0
        rows.append({"dt": dt, "status": "completed" if res.completed else str(res.exit),
                     "d_mm": 1e3 * float(x[-1, 1]), "v1_error_mm_s": 1e3 * (x[-1, 4] - 3.0),
                     "bhat": float(x[-1, 6]),
                     "tau_peak": [float(np.max(np.abs(res.tau[:, i]))) for i in range(2)],
                     "tau2_late_max": float(np.max(np.abs(res.tau[late, 1])))
                     if np.any(late) else None,
                     "lambda_dt": rate * dt})
    return rows


def convergence() -> dict:
    """``python -m runtime.sim.engine.convergence --rk4`` (the tolerance study), and
    Section V on the compiled RK4 at steps from 1 ms to 10 us."""
    from runtime.sim.engine import convergence as conv
    from runtime.sim.loop import simulate
    from runtime.sim.scenario import Scenario

    rows = conv.study() + conv.rk4_rows()
    for r in rows:
        r.pop("wall_s", None)  # a timing of a loaded machine; the bench has the timings
    stiff = simulate(Scenario.paper()).metadata["stiffness"]
    rate = stiff["rate_estimate"]
    return {"command": "python -m runtime.sim.engine.convergence --rk4", "rows": rows,
            "rk4_steps": {"rate_estimate": rate, "chi_max_late": stiff["chi_max_late"],
                          "rows": _rk4_steps(rate)}}


def _copy(study_file: str, keep: Callable[[dict], dict], make: str) -> Callable[[], dict]:
    def produce() -> dict:
        file = ROOT / study_file
        if not file.is_file():
            raise SystemExit(f"refresh: {study_file} not found: run `{make}` first")
        return {"command": make, **keep(json.loads(file.read_text()))}

    produce.__doc__ = f"``{make}``: the part of ``{study_file}`` the docs read."
    return produce


def _compare_keep(rep: dict) -> dict:
    from runtime.studies.compare.runner import reference

    return reference(rep)


def _robustness_keep(rep: dict) -> dict:
    from runtime.studies.robustness.report import compact

    return compact(rep)


def _bench_keep(rep: dict) -> dict:
    return {k: v for k, v in rep.items() if not isinstance(v, (list,)) or len(v) < 50}


def mcu() -> dict:
    """``make c-check``: flash, RAM, stack and instructions per step of the bundle in
    ``out/embedded`` (:mod:`docsgen.mcu`)."""
    import casadi as ca

    from docsgen.mcu import read_bundle
    from runtime.control.artifacts import casadi_function

    law = casadi_function("nhtrack_controller")
    # a / b and the shared reciprocals 1 / b (derive/reciprocals.py): each is a vdiv.
    divisions = sum(1 for k in range(law.n_instructions())
                    if law.instruction_id(k) in (ca.OP_DIV, ca.OP_INV))
    return {"command": "make c-check", **read_bundle(ROOT / "out" / "embedded"),
            "law": {"function": law.name(), "instructions": law.n_instructions(),
                    "divisions": divisions}}


PRODUCERS: dict[str, Callable[[], dict]] = {
    "section_v": section_v,
    "follow_track": follow_track,
    "sampled_1khz": sampled_1khz,
    "convergence": convergence,
    "compare": _copy("out/compare/compare.json", _compare_keep, "make compare"),
    "robustness": _copy("out/robustness/report.json", _robustness_keep, "make robustness"),
    "bench": _copy("out/bench/bench.json", _bench_keep, "make bench"),
    "mcu": mcu,
    "physics": _copy("out/physics/summary.json", lambda rep: rep, "make physics"),
    "vehicles": _copy("out/vehicles/derive.json", lambda rep: rep, "python -m derive.vehicles"),
}


def write(name: str, data: dict) -> Path:
    from runtime.studies._json import clean

    file = RESULTS / f"{name}.json"
    data = {"refreshed_at": _git(), **data}
    file.write_text(json.dumps(clean(data), indent=1, sort_keys=True) + "\n")
    return file


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m docsgen refresh",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("names", nargs="*", help=f"results to refresh: {', '.join(PRODUCERS)}")
    ap.add_argument("--list", action="store_true", help="name each result and its producer")
    args = ap.parse_args(argv)
    if args.list or not args.names:
        for name, fn in PRODUCERS.items():
            print(f"{name:14s} {(fn.__doc__ or '').split(chr(10))[0]}")
        return 0
    unknown = [n for n in args.names if n not in PRODUCERS]
    if unknown:
        print(f"refresh: unknown result {', '.join(unknown)}; known: {', '.join(PRODUCERS)}",
              file=sys.stderr)
        return 2
    for name in args.names:
        t0 = time.perf_counter()
        file = write(name, PRODUCERS[name]())
        print(f"refresh: wrote {file.relative_to(ROOT)} in {time.perf_counter() - t0:.1f} s")
    print("refresh: now run `make docs`")
    return 0
