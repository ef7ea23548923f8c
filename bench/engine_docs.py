"""The reference integrator's measurements in the docs: a committed JSON and marked blocks.

``python -m bench.engine --json results/engine.json --docs docs/performance.md
docs/simulation.md`` runs :func:`bench.engine.measure`, writes the JSON and renders the
blocks between ``<!-- engine:NAME:begin -->`` and ``<!-- engine:NAME:end -->`` in each
doc (``--render-only`` renders from an existing JSON).  ``tests/test_engine_docs.py``
fails when a block and the committed JSON disagree.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
from pathlib import Path

BLOCKS = ("performance", "section_v", "lap")


def _begin(name: str) -> str:
    return f"<!-- engine:{name}:begin -->"


def _end(name: str) -> str:
    return f"<!-- engine:{name}:end -->"


def _s(x: float) -> str:
    return f"{x:.3f} s" if x < 10 else f"{x:.1f} s"


def _performance(r: dict) -> str:
    a = r["sim_engine_agreement"]
    cs, ss = a["section_v"]["compiled"], a["section_v"]["sx"]
    lc = a["lap_csv"]["compiled"]
    load0, load1 = r["sim_engine_loadavg_at_start"][0], r["sim_engine_loadavg_at_end"][0]
    rows = [
        ("`sim_section_v_s` / `_sx_s`: Section V, 20 s, end to end",
         r["sim_section_v_s"], r["sim_section_v_sx_s"], "<= 0.4x"),
        ("`sim_section_v_main_call_s` / `_sx_s`: its solver call alone (20,000 outputs)",
         r["sim_section_v_main_call_s"], r["sim_section_v_main_call_sx_s"], ""),
        ("`sim_lap_csv_s` / `_sx_s`: a lap of `examples/data/track.csv`, end to end",
         r["sim_lap_csv_s"], r["sim_lap_csv_sx_s"], "<= 0.3x"),
    ]
    lines = [
        f"Measured by `python -m bench.engine` ({r.get('machine', '2-core KVM guest')}; load "
        f"average {load0:.1f} at the start, {load1:.1f} at the end): medians of interleaved "
        "repeats, warm (the closed loop built, the library loaded), CVODES at rtol 1e-10, "
        "atol 1e-12.",
        "",
        "| key | compiled | SX virtual machine | ratio | target |",
        "|---|---|---|---|---|",
        *[f"| {what} | {_s(x)} | {_s(y)} | {x / y:.2f}x | {tgt} |" for what, x, y, tgt in rows],
        "",
        f"Work: Section V {cs['steps']} steps, {cs['rhs_evaluations']} RHS and "
        f"{cs['jacobian_evaluations']} Jacobian evaluations compiled ({ss['steps']}, "
        f"{ss['rhs_evaluations']}, {ss['jacobian_evaluations']} in the SX virtual machine); "
        f"the lap {lc['steps']} steps, {r['sim_lap_csv_steps_per_km']:,.0f} per km "
        f"(`sim_lap_csv_steps_per_km`), "
        f"{r['sim_lap_csv_work_per_km']['error_test_failures']:,.0f} error-test failures per "
        f"km. A structure's library is generated and compiled once: "
        f"{r['sim_engine_cold_build_s']:.1f} s into an empty cache "
        "(`sim_engine_cold_build_s`).",
    ]
    return "\n".join(lines)


def _section_v(r: dict) -> str:
    a = r["sim_engine_agreement"]
    cols = [a["section_v"]["compiled"], a["section_v"]["sx"],
            a["section_v_rtol_1e-12"]["compiled"], a["section_v_rtol_1e-12"]["sx"]]

    def row(name, fmt):
        return f"| {name} | " + " | ".join(fmt(c) for c in cols) + " |"

    lines = [
        "| Section V, 20 s | compiled (default), rtol 1e-10 | SX virtual machine, rtol 1e-10 "
        "| compiled, rtol 1e-12 | SX, rtol 1e-12 |",
        "|---|---|---|---|---|",
        row("final d [mm]", lambda c: f"{1e3 * c['d_final_m']:.10f}"),
        row("chat(20 s)", lambda c: f"{c['chat_final']:.10f}"),
        row("max\\|tau1\\| [N m]", lambda c: f"{c['tau_max_abs'][0]:.8f}"),
        row("max\\|tau2\\| [N m]", lambda c: f"{c['tau_max_abs'][1]:.8f}"),
        row("steps", lambda c: f"{c['steps']}"),
        row("RHS evaluations", lambda c: f"{c['rhs_evaluations']}"),
        row("Jacobian evaluations", lambda c: f"{c['jacobian_evaluations']}"),
    ]
    return "\n".join(lines)


def _lap(r: dict) -> str:
    a = r["sim_engine_agreement"]
    rows = [("CVODES rtol 1e-10 (default), compiled", a["lap_csv"]["compiled"]),
            ("CVODES rtol 1e-11, compiled", a["lap_csv_rtol_1e-11"]["compiled"]),
            ("CVODES rtol 1e-10, SX virtual machine", a["lap_csv"]["sx"])]
    lines = ["| integrator | steps | wall | max / RMS \\|d\\| after the transient | "
             "max \\|tau1\\|, \\|tau2\\| after | transient peaks |",
             "|---|---|---|---|---|---|"]
    for name, f in rows:
        lines.append(
            f"| {name} | {f['steps']:,} | {f['wall_s']:.1f} s | {1e3 * f['d_max_m']:.6f} / "
            f"{1e3 * f['d_rms_m']:.6f} mm | {f['tau_late_max'][0]:.4g}, "
            f"{f['tau_late_max'][1]:.4g} N m | {f['tau1_peak']:.2f}, {f['tau2_peak']:.2f} N m |")
    return "\n".join(lines)


RENDER = {"performance": _performance, "section_v": _section_v, "lap": _lap}


def render(r: dict) -> dict[str, str]:
    """Every block's markdown from the measurements ``r``."""
    return {name: RENDER[name](r) for name in BLOCKS}


def blocks_in(text: str) -> dict[str, str]:
    """The blocks a doc has, by name (their content between the markers, stripped)."""
    out = {}
    for name in BLOCKS:
        m = re.search(re.escape(_begin(name)) + r"(.*?)" + re.escape(_end(name)), text, re.S)
        if m:
            out[name] = m.group(1).strip()
    return out


def update(doc: Path, blocks: dict[str, str]) -> list[str]:
    """Replace the blocks ``doc`` has; returns their names."""
    text = doc.read_text(encoding="utf-8")
    done = []
    for name in blocks_in(text):
        pattern = re.escape(_begin(name)) + r".*?" + re.escape(_end(name))
        text = re.sub(pattern, lambda _m, n=name: f"{_begin(n)}\n{blocks[n]}\n{_end(n)}", text,
                      flags=re.S)
        done.append(name)
    doc.write_text(text, encoding="utf-8")
    return done


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.engine",
                                 description="the reference integrator's bench and its docs")
    ap.add_argument("--json", type=Path, default=Path("out/bench/engine.json"))
    ap.add_argument("--docs", type=Path, nargs="*", default=[])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--render-only", action="store_true",
                    help="render the docs from the existing --json")
    args = ap.parse_args(argv)
    if args.render_only:
        r = json.loads(args.json.read_text())
    else:
        from bench import engine

        r = engine.measure(args.repeat)
        r["machine"] = f"{platform.machine()}, {len(os.sched_getaffinity(0))} cores"
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(r, indent=1, sort_keys=True) + "\n")
        print(f"wrote {args.json}", file=sys.stderr)
    blocks = render(r)
    for doc in args.docs:
        print(f"{doc}: {', '.join(update(doc, blocks)) or 'no engine blocks'}", file=sys.stderr)
    print(blocks["performance"])
    return 0
