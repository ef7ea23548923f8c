"""The robustness Monte Carlo's cases on the reference integrator (``python -m
runtime.studies.reference_check --out DIR``).

Part 1 of ``make robustness`` runs its 500 cases (100 from the paper's initial
state with a sampled robot, 200 + 200 with sampled initial states on the circle
and the varying-curvature path) in the compiled RK4 rollout at 40 us, where the
robust term's boundary layer is far from resolved in the domain strata.  This
runs the same cases (:func:`runtime.studies.robustness._monte_carlo.mc_cases`)
on CVODES (``runtime.sim.engine``) and tallies the statuses, the final errors of
the completed runs and the SUNDIALS flags of the failed ones, by stratum and by
chi(0).  Writes ``reference_check.json`` (every run) and prints the tables;
``--stride k`` runs every k-th case.
"""

from __future__ import annotations

import argparse
import collections
import json
import re
import sys
import time
from pathlib import Path

import numpy as np
import tqdm

from runtime.sim.engine import run
from runtime.sim.rollout import RolloutCase
from runtime.sim.scenario import Scenario
from runtime.studies.robustness._monte_carlo import mc_cases
from runtime.studies.robustness._reference import scenario_of as robustness_scenario
from runtime.studies.robustness._settings import Campaign

CHI_BINS = (0.0, 1e2, 1e3, 1e4, 1e5, np.inf)


def scenario_of(name: str, case: RolloutCase) -> Scenario:
    """The :class:`Scenario` of a compiled-rollout case (constant speed, flat ground),
    with the rollout's step and the integration's automatic output grid."""
    return robustness_scenario(name, case, record_interval=None, dt=case.dt)


def check(campaign: Campaign, stride: int = 1, progress: bool = True) -> list[dict]:
    rows = []
    cases = list(enumerate(mc_cases(campaign)))[::stride]
    for i, (group, case) in tqdm.tqdm(cases, disable=not progress, unit="run"):
        t0 = time.perf_counter()
        res = run(scenario_of(f"mc{i}", case))
        flag = re.search(r"\b((?:CV|IDA)_[A-Z_]+)\b", res.reason)
        rows.append({"i": i, "group": group.value, "status": res.status.value,
                     "flag": flag.group(1) if flag else None,
                     "t_end": float(res.t[-1]) if len(res) else 0.0,
                     "chi0": float(res["chi"][0]) if len(res) else float("nan"),
                     "final_abs_d": float(abs(res["d"][-1])) if len(res) else None,
                     "steps": res.metadata["integrator"]["steps"],
                     "wall_s": time.perf_counter() - t0, "reason": res.reason})
    return rows


def tables(rows: list[dict]) -> str:
    lines = ["| stratum | runs | completed | in the ball (final \\|d\\| < 5 cm) | solver_failure "
             "| domain_error | max final \\|d\\| | failures by flag | latest failure |",
             "|---|---|---|---|---|---|---|---|---|"]
    for group in dict.fromkeys(r["group"] for r in rows):
        rs = [r for r in rows if r["group"] == group]
        done = [r for r in rs if r["status"] == "completed"]
        fail = [r for r in rs if r["status"] == "solver_failure"]
        dom = [r for r in rs if r["status"] in ("domain_error", "nonfinite")]
        fd = [r["final_abs_d"] for r in done]
        flags = collections.Counter(r["flag"] for r in fail)
        lines.append(
            f"| {group} | {len(rs)} | {len(done)} | {sum(d < 0.05 for d in fd)} | {len(fail)} "
            f"| {len(dom)} | {max(fd) * 1e3 if fd else float('nan'):.1f} mm | "
            f"{', '.join(f'{k} {v}' for k, v in flags.most_common())} | "
            f"{max((r['t_end'] for r in fail), default=float('nan')):.3g} s |")
    dom = [r for r in rows if r["group"] != "paper_ic"]
    if dom:
        chi = np.array([r["chi0"] for r in dom])
        ok = np.array([r["status"] == "completed" for r in dom])
        head, cells = [], []
        for lo, hi in zip(CHI_BINS[:-1], CHI_BINS[1:], strict=True):
            m = (chi >= lo) & (chi < hi)
            head.append(f"{lo:g}-{hi:g}")
            cells.append(f"{int(ok[m].sum())}/{int(m.sum())}")
        lines += ["", "| chi(0) (domain strata) | " + " | ".join(head) + " |",
                  "|---|" + "---|" * len(head), "| completed | " + " | ".join(cells) + " |"]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m runtime.studies.reference_check",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/reference_check"))
    ap.add_argument("--stride", type=int, default=1, help="run every k-th case")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = check(Campaign.full(), args.stride, progress=not args.no_progress)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "reference_check.json").write_text(json.dumps(rows, indent=1) + "\n")
    print(tables(rows))
    print(f"{len(rows)} runs in {time.perf_counter() - t0:.0f} s; wrote "
          f"{args.out / 'reference_check.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
