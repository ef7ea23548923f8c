"""The tolerance study behind the reference integrator's default tolerances.

``python -m runtime.sim.engine.convergence``: Section V (20 s, path frame) on
CVODES with the tolerances tightened a decade at a time, ``(rtol, atol) =
(1e-6, 1e-8) ... (1e-12, 1e-14)``, plus IDAS at the default: every reported
figure (final d, theta, v1 - v1*, chat(20 s), the bhat range, the torque peaks
refined below the grid) with the solver's work.  The default (1e-10, 1e-12) is a
decade tighter than the first tolerance at which the figures stop moving at the
digits docs/simulation.md quotes.  With ``--rk4`` it adds the compiled RK4
rollout at 40, 20 and 10 us (the old reference) for the old-vs-new table.
Writes ``convergence.json`` and ``convergence.md`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from runtime.sim.scenario import Frame, Scenario, Solver

TOLERANCES = ((1e-6, 1e-8), (1e-7, 1e-9), (1e-8, 1e-10), (1e-9, 1e-11), (1e-10, 1e-12),
              (1e-11, 1e-13), (1e-12, 1e-14))
#: Figures of a run, as quoted (name, unit, format).
FIGURES = (("d", "mm", "{:.7f}"), ("theta", "rad", "{:.3e}"), ("v1_error", "mm/s", "{:.7f}"),
           ("chat", "", "{:.8f}"), ("bhat_min", "", "{:.8f}"), ("bhat_max", "", "{:.8f}"),
           ("tau1_peak", "N m", "{:.6f}"), ("tau2_peak", "N m", "{:.6f}"))


def figures(result) -> dict[str, float]:
    """The quoted numbers of a Section V run (lengths in mm, torques in N m)."""
    f = result.final()
    s = result.summary()
    return {"d": 1e3 * f["d"], "theta": f["theta"], "v1_error": 1e3 * f["v1_error"],
            "chat": f["chat"], "bhat_min": s["bhat"]["min"], "bhat_max": s["bhat"]["max"],
            "tau1_peak": s["tau_max_abs"][0], "tau2_peak": s["tau_max_abs"][1]}


def study(t_final: float = 20.0, tolerances=TOLERANCES, frame: Frame = Frame.PATH) -> list[dict]:
    """One row per (solver, rtol, atol): the figures, the work and the wall time."""
    from runtime.sim.loop import simulate

    rows = []
    cases = [(Solver.CVODES, r, a) for r, a in tolerances] + [(Solver.IDAS, 1e-10, 1e-12)]
    for solver, rtol, atol in cases:
        sc = Scenario.paper(t_final=t_final, frame=frame).replace(
            integration=dict(solver=solver, rtol=rtol, atol=atol))
        t0 = time.perf_counter()
        res = simulate(sc)
        wall = time.perf_counter() - t0
        integ = res.metadata["integrator"]
        rows.append({"solver": solver.value, "rtol": rtol, "atol": atol,
                     "status": res.status.value, "figures": figures(res),
                     "steps": integ["steps"], "rhs_evaluations": integ["rhs_evaluations"],
                     "wall_s": wall})
    return rows


def rk4_rows(t_final: float = 20.0, steps=(4e-5, 2e-5, 1e-5)) -> list[dict]:
    """The compiled RK4 rollout (continuous scheme, path frame) at fixed steps."""
    from runtime.sim.rollout import CompiledRollout, RolloutCase, Scheme

    runner = CompiledRollout()
    rows = []
    for dt in steps:
        case = RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=dt, t_final=t_final)
        t0 = time.perf_counter()
        res = runner.run(case)
        wall = time.perf_counter() - t0
        x = res.state
        d, th, v1 = x[-1, 1], x[-1, 2], x[-1, 4]
        u_err = 3.0 * ((1 - 0.2 * d) / np.cos(th) - 1)
        # v1 - v1* at the end (the law regulates u1; v1* = 3 is constant here)
        rows.append({"solver": f"rk4 {dt * 1e6:g} us (compiled)", "rtol": None, "atol": None,
                     "status": "completed" if res.completed else str(res.exit),
                     "figures": {"d": 1e3 * d, "theta": th, "v1_error": 1e3 * (v1 - 3.0),
                                 "chat": x[-1, 7], "bhat_min": float(x[:, 6].min()),
                                 "bhat_max": float(x[:, 6].max()),
                                 "tau1_peak": float(np.abs(res.tau[:, 0]).max()),
                                 "tau2_peak": float(np.abs(res.tau[:, 1]).max())},
                     "steps": case.n_steps, "rhs_evaluations": 4 * case.n_steps,
                     "wall_s": wall, "u1_error_check": 1e3 * u_err})
    return rows


def markdown(rows: list[dict]) -> str:
    head = ["solver", "rtol", "atol"] + [f"{n} [{u}]" if u else n for n, u, _ in FIGURES] + [
        "steps", "RHS evals", "wall [s]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["solver"], "" if r["rtol"] is None else f"{r['rtol']:g}",
                 "" if r["atol"] is None else f"{r['atol']:g}"]
        cells += [fmt.format(r["figures"][n]) for n, _, fmt in FIGURES]
        cells += [str(r["steps"]), str(r["rhs_evaluations"]), f"{r['wall_s']:.3f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m runtime.sim.engine.convergence",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/convergence"))
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--rk4", action="store_true", help="add the compiled RK4 rows")
    args = ap.parse_args(argv)
    rows = study(args.t_final)
    if args.rk4:
        rows += rk4_rows(args.t_final)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "convergence.json").write_text(json.dumps(rows, indent=1) + "\n")
    text = markdown(rows)
    (args.out / "convergence.md").write_text(text)
    print(text)
    print(f"wrote {args.out}/convergence.json, convergence.md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
