"""What a controller step costs on the emulated Cortex-M, as bench keys and as a study.

``measure()`` (called by ``make bench``): the bundle of the committed ``generated/``
exported to a temporary directory and its ``make bench`` run for the -O2 builds
(QEMU ``-icount`` + SysTick, embedded/arm/bench.c): the mean instructions of
``nhtrack_step_validated`` (the documented firmware call) over the paper trajectory,
``mcu_instructions_m7_f64`` (Cortex-M7, double) and ``mcu_instructions_m4f_f32``
(Cortex-M4F, float), and beside them the cycles that the instruction-class model of
embedded/tools/trace_mix.awk gives for one traced call (``mcu_cycles_estimate_*``:
an estimate, not a measurement). All null when the ARM tools are missing.

``python -m bench.mcu levers --out out/mcu-levers --docs docs/embedded-cost.md``
(``make mcu-levers``): every emission pass (derive/emission.py) off, alone and all
together, and compiler options on the generated file, each derived, exported and
measured the same way; writes ``levers.json`` and the page with its JSON block.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TOOLS = ("make", "cc", "arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-objdump",
         "qemu-system-arm")
#: The builds the keys come from: (bundle config, key suffix).
TARGETS = (("m7-O2", "m7_f64"), ("m4f-O2", "m4f_f32"))


#: (name, value of the bench dict, op, bound) for bench/__main__.py's targets; a key
#: that is null (no ARM tools) is reported as a miss with no value.
BENCH_TARGETS = (
    ("mcu_instructions_m7_f64 <= 3000 (nhtrack_step_validated, paper)",
     lambda r: r["mcu_instructions_m7_f64"], "<=", 3000.0),
    ("mcu_instructions_m4f_f32 <= 2500 (nhtrack_step_validated, paper)",
     lambda r: r["mcu_instructions_m4f_f32"], "<=", 2500.0),
)
#: Rows of bench/__main__.py's table.
TABLE_ROWS = (
    ("mcu_instructions_m7_f64", "instr", "nhtrack_step_validated, Cortex-M7 double -O2"),
    ("mcu_cycles_estimate_m7_f64", "cycles", "  estimated cycles (class model, one call)"),
    ("mcu_instructions_m4f_f32", "instr", "nhtrack_step_validated, Cortex-M4F float -O2"),
    ("mcu_cycles_estimate_m4f_f32", "cycles", "  estimated cycles (class model, one call)"),
)


def missing_tools() -> list[str]:
    return [t for t in TOOLS if shutil.which(t) is None]


def parse_bench(text: str) -> dict[str, dict]:
    """``bench NAME n min mean max`` lines of arm/bench.c."""
    out = {}
    for m in re.finditer(r"^bench (\S+) (\d+) (\S+) (\S+) (\S+)$", text, re.M):
        out[m.group(1)] = {"n": int(m.group(2)), "min": float(m.group(3)),
                           "mean": float(m.group(4)), "max": float(m.group(5))}
    return out


def parse_mix(text: str) -> dict:
    """The traced call of tools/trace_mix.awk: totals per group, class, divisions."""
    out: dict = {"groups": {}, "classes": {}, "divsqrt": {}}
    for line in text.splitlines():
        f = line.split()
        if not f:
            continue
        if f[0] == "mix":
            out["instructions"] = int(f[3])
        elif f[0] == "group":
            out["groups"][f[1]] = int(f[2])
        elif f[0] == "class":
            name, n, cyc = line[len("class "):].split("|")
            out["classes"][name] = {"instructions": int(n), "cycles_estimate": int(cyc)}
        elif f[0] == "divsqrt":
            out["divsqrt"].setdefault(f[1], {})[f[2]] = int(f[3])
        elif f[0] == "cycles_estimate":
            out["cycles_estimate"] = int(f[2])
    return out


def run_bundle(dest: Path, configs: tuple[str, ...], arm_gen_flags: str = "",
               make_vars: tuple[str, ...] = ()) -> dict:
    """``make`` the bench and trace of ``configs`` in the exported bundle ``dest``;
    ``make_vars``: more ``NAME=value`` assignments for the bundle's make."""
    targets = [f"build/bench/{c}{s}.txt" for c in configs for s in ("", "-mix")]
    cmd = ["make", "-s", "-j2", "-C", str(dest), f"ARM_GEN_FLAGS={arm_gen_flags}", *make_vars,
           *targets]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    out = {}
    for c in configs:
        bench = parse_bench((dest / "build" / "bench" / f"{c}.txt").read_text())
        mix = parse_mix((dest / "build" / "bench" / f"{c}-mix.txt").read_text())
        out[c] = {"bench": bench, "traced_step_validated": mix}
    return out


def _keys(results: dict) -> dict:
    keys: dict = {}
    for cfg, suffix in TARGETS:
        r = results[cfg]
        keys[f"mcu_instructions_{suffix}"] = r["bench"]["step_validated_paper"]["mean"]
        keys[f"mcu_cycles_estimate_{suffix}"] = r["traced_step_validated"]["cycles_estimate"]
    return keys


def measure(configs: tuple[str, ...] = tuple(c for c, _ in TARGETS)) -> dict:
    """The bench keys (null without the ARM tools) and the per-build details."""
    nulls = {f"mcu_{k}_{s}": None for _, s in TARGETS for k in ("instructions", "cycles_estimate")}
    missing = missing_tools()
    if missing:
        return {**nulls, "mcu": {"note": f"not measured: {', '.join(missing)} not found "
                                          "(apt-get install gcc-arm-none-eabi "
                                          "libnewlib-arm-none-eabi qemu-system-arm)"}}
    from runtime.export import export

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="nhtrack-mcu-") as tmp:
        dest = export(Path(tmp) / "bundle", measure=False)
        results = run_bundle(dest, configs)
    return {**_keys(results), "mcu": {
        "builds": results, "wall_s": time.perf_counter() - t0,
        "what": "mean instructions of nhtrack_step_validated over the paper trajectory "
                "(QEMU -icount, SysTick); cycles: instruction-class model of one traced call "
                "(an estimate)"}}


# ---------------------------------------------------------------- the levers study

@dataclass(frozen=True)
class Variant:
    """One way to emit and compile the law."""

    name: str
    what: str
    emission: dict
    arm_gen_flags: str = ""
    make_vars: tuple[str, ...] = ()


NONE = {"share_trig": False, "share_reciprocals": False, "larger_operand_first": False,
        "hoist_pointer_tests": False, "explicit_spills": False}
ALL = {k: True for k in NONE}
VARIANTS = (
    Variant("derived", "the law as derived, CasADi's C as written", NONE),
    Variant("hoist_pointer_tests", "each pointer tested once (C text)",
            {**NONE, "hoist_pointer_tests": True}),
    Variant("larger_operand_first", "Sethi-Ullman order of the C statements",
            {**NONE, "larger_operand_first": True}),
    Variant("share_trig", "tan(x) = sin(x)/cos(x) where cos(x) is needed",
            {**NONE, "share_trig": True}),
    Variant("share_reciprocals", "each repeated divisor's reciprocal once",
            {**NONE, "share_reciprocals": True}),
    Variant("explicit_spills", "explicit spills of the double law (with hoist_pointer_tests, "
            "which it needs)", {**NONE, "hoist_pointer_tests": True, "explicit_spills": True}),
    Variant("all_but_spills", "all but explicit_spills", {**ALL, "explicit_spills": False}),
    Variant("all", "all five (the committed generated/)", ALL),
    Variant("all_m4_tune", "all five, the float law at GCC's Cortex-M4 tuning "
            "(M4F_GEN_TUNE=)", ALL, "", ("M4F_GEN_TUNE=",)),
    Variant("all_no_sched1", "all five, generated file with -fno-schedule-insns", ALL,
            "-fno-schedule-insns"),
    Variant("all_gen_Os", "all five, generated file at -Os (the API at -O2)", ALL, "-Os"),
)


def _variant_generated(tmp: Path, v: Variant) -> Path:
    """``python -m derive`` with the variant's passes, in a fresh interpreter."""
    out = tmp / f"generated-{v.name}"
    flags = {k: "--no-" + k.replace("_", "-") for k in NONE}
    cmd = [sys.executable, "-m", "derive", "--out", str(out),
           *[flags[k] for k, on in v.emission.items() if not on]]
    subprocess.run(cmd, check=True, cwd=REPO, capture_output=True, text=True)
    return out


def levers(out_dir: Path) -> dict:
    from runtime.export import export

    missing = missing_tools()
    if missing:
        raise SystemExit(f"bench.mcu levers: {', '.join(missing)} not found")
    rows = []
    with tempfile.TemporaryDirectory(prefix="nhtrack-levers-") as tmp_s:
        tmp = Path(tmp_s)
        for v in VARIANTS:
            t0 = time.perf_counter()
            gen = _variant_generated(tmp, v)
            dest = export(tmp / f"bundle-{v.name}", measure=False, generated_dir=gen)
            res = run_bundle(dest, tuple(c for c, _ in TARGETS), v.arm_gen_flags, v.make_vars)
            man = json.loads((gen / "manifest.json").read_text())
            row = {"variant": v.name, "what": v.what, "emission": v.emission,
                   "arm_gen_flags": v.arm_gen_flags, "make_vars": list(v.make_vars),
                   "casadi_instructions": man["functions"]["nhtrack_controller"]["n_instructions"],
                   "builds": {}}
            for cfg, suffix in TARGETS:
                b, mix = res[cfg]["bench"], res[cfg]["traced_step_validated"]
                row["builds"][suffix] = {
                    "step_validated_paper": b["step_validated_paper"]["mean"],
                    "step_validated_random": b["step_validated_random"]["mean"],
                    "step_paper": b["step_paper"]["mean"],
                    "law_paper": b["law_paper"]["mean"],
                    "domain_paper": b["domain_paper"]["mean"],
                    "traced": mix}
            rows.append(row)
            print(f"bench.mcu levers: {v.name}: "
                  + ", ".join(f"{s} {row['builds'][s]['step_validated_paper']:.0f}"
                              for _, s in TARGETS)
                  + f" ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    from derive.emission import SPILL_REGISTERS

    result = {"variants": rows, "machine_load": list(os.getloadavg()),
              "spill_registers": SPILL_REGISTERS,
              "targets": {cfg: suffix for cfg, suffix in TARGETS}}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "levers.json").write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.mcu", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("measure", help="the bench keys of the committed generated/ (JSON)")
    lv = sub.add_parser("levers", help="every emission pass and compiler option measured")
    lv.add_argument("--out", type=Path, default=Path("out/mcu-levers"))
    lv.add_argument("--docs", type=Path, default=None,
                    help="also write the Markdown page (docs/embedded-cost.md)")
    args = ap.parse_args(argv)
    if args.cmd == "measure":
        print(json.dumps(measure(), indent=1, sort_keys=True))
        return 0
    result = levers(args.out)
    if args.docs is not None:
        from bench.mcu_page import render

        args.docs.write_text(render(result))
        print(f"bench.mcu levers: wrote {args.docs}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
