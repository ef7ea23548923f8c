"""``python -m derive.vehicles``: derive every vehicle, measure, write ``<out>/derive.json``.

Per vehicle: the chain length, the CasADi instruction count of the law (and of its
domain function), the derivation time (the median of ``--repeat`` fresh processes,
so no vehicle profits from another's SymPy cache, and all four in one process as
``make derive`` would run them), the nominal identity at 50 digits, and the
kinematic and the dynamic closed loop on Section V's circle
(derive/vehicles/section_v.py) at the default tolerances and one refinement
further (``converged``), with the steady state against the geometry's formula.
``python -m docsgen refresh vehicles`` copies it to ``results/vehicles.json``, from
which ``make docs`` renders docs/vehicles.md's tables (``docsgen.tables``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from derive.vehicles import VEHICLES, vehicle

_CHILD = """
import time
from derive.pipeline.assemble import build_vehicle_controller
from derive.vehicles import vehicle
v = vehicle({name!r})
t0 = time.perf_counter()
build = build_vehicle_controller(v)
print(time.perf_counter() - t0)
"""


def fresh_process_seconds(name: str, repeat: int) -> list[float]:
    """Seconds of ``build_vehicle_controller`` in ``repeat`` fresh interpreters."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    out = []
    for _ in range(repeat):
        res = subprocess.run([sys.executable, "-c", _CHILD.format(name=name)], env=env,
                             capture_output=True, text=True, check=True)
        out.append(float(res.stdout.strip().splitlines()[-1]))
    return out


def measure(names: list[str], repeat: int) -> dict:
    from derive.pipeline.assemble import build_vehicle_controller
    from derive.pipeline.numeric import nominal_identity
    from derive.vehicles.section_v import (
        PLANT,
        RADIUS,
        T_END,
        TRUE_GEOMETRY,
        V1_REF,
        circle_dynamic_figures,
        circle_figures,
    )

    rows, t_all = [], 0.0
    for name in names:
        t0 = time.perf_counter()
        build = build_vehicle_controller(vehicle(name))
        t_one = time.perf_counter() - t0
        t_all += t_one
        chain = build.chain
        _, fig = circle_figures(chain)
        _, tight = circle_figures(chain, rtol=1e-12, atol=1e-14)
        moved = max([abs(fig["d_final"] - tight["d_final"])]
                    + [abs(fig["measured"][k] - tight["measured"][k]) for k in fig["measured"]])
        dyn = circle_dynamic_figures(build)
        dyn_tight = circle_dynamic_figures(build, rtol=1e-12, atol=1e-14)
        dyn_moved = max([abs(dyn["d_final"] - dyn_tight["d_final"]),
                         abs(dyn["d_rms_late"] - dyn_tight["d_rms_late"])]
                        + [abs(dyn["measured"][k] - dyn_tight["measured"][k])
                           for k in dyn["measured"]])
        peak_moved = max(abs(a - b) for a, b in zip(dyn["tau_max_abs"], dyn_tight["tau_max_abs"],
                                                    strict=True))
        fresh = fresh_process_seconds(name, repeat)
        veh = build.vehicle
        rows.append({
            "vehicle": name, "description": veh.description, "chain_length": chain.n,
            "states": list(veh.state_names),
            "drift_parameters": [str(p.symbol) for p in veh.drift_parameters],
            "input_gains": [str(g.symbol) for g in veh.input_gains],
            "curvature_inputs": veh.curvature_order + 1, "n_params": len(build.params),
            "instructions": build.controller.n_instructions(),
            "domain_instructions": build.domain.n_instructions(),
            "derive_s_fresh_median": statistics.median(fresh), "derive_s_fresh": fresh,
            "derive_s_in_sequence": t_one,
            "nominal_identity_max_rel": nominal_identity(chain, n=4),
            "geometry": TRUE_GEOMETRY[name], "circle": fig,
            "circle_tolerance_change": moved, "plant": PLANT[name], "dynamic": dyn,
            "dynamic_tolerance_change": dyn_moved, "dynamic_peak_tolerance_change": peak_moved,
            "converged": {"rtol": 1e-12, "atol": 1e-14, "circle": tight, "dynamic": dyn_tight},
            "formulas": dict(veh.steady_state.formulas),
        })
    return {
        "command": "python -m derive.vehicles", "rtol": 1e-10, "atol": 1e-12,
        "radius": RADIUS, "v1_ref": V1_REF, "t_end": T_END, "rows": rows,
        "derive_s_all_in_one_process": t_all, "repeat": repeat,
        "circle_tolerance_change_max": max(r["circle_tolerance_change"] for r in rows),
        "dynamic_tolerance_change_max": max(r["dynamic_tolerance_change"] for r in rows),
        "load_average": list(os.getloadavg()), "cpu_count": os.cpu_count(),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m derive.vehicles", description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("out/vehicles"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--vehicle", action="append", choices=sorted(VEHICLES))
    args = ap.parse_args(argv)
    data = measure(args.vehicle or list(VEHICLES), args.repeat)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "derive.json").write_text(json.dumps(data, indent=1, default=float) + "\n")
    for r in data["rows"]:
        print(f"{r['vehicle']:16s} n={r['chain_length']} {r['instructions']:5d} instructions "
              f"{r['derive_s_fresh_median']:6.2f} s  identity {r['nominal_identity_max_rel']:.1e}"
              f"  d_final {1e3 * r['circle']['d_final']:+.4f} mm")
    print(f"wrote {args.out / 'derive.json'}; `python -m docsgen refresh vehicles`, then "
          "`make docs`")
    return 0
