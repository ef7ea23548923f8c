"""docs/embedded-cost.md from the levers study of bench/mcu.py (``make mcu-levers``)."""

from __future__ import annotations

import json

HEAD = """<!-- Written by `make mcu-levers` (python -m bench.mcu levers --docs
docs/embedded-cost.md) from its levers.json, the JSON block at the end. DO NOT EDIT. -->
# What a controller step costs on a Cortex-M, lever by lever

The firmware call is `nhtrack_step_validated` (parameters validated once by
`nhtrack_configure`). Each row below is the law derived with a set of emission passes
(`derive/emission.py`), exported (`make c-export`) and measured by the bundle's
`make bench`: QEMU `-icount shift=7` with SysTick counting executed instructions
(a calibrated count; QEMU does not depend on the machine's load, so these are exact
and repeatable), the mean over the 20,001 states of the paper's 20 s sampled-data
trajectory, built with `arm-none-eabi-gcc -O2` for a Cortex-M7 in double
(`-mfpu=fpv5-d16`) and a Cortex-M4F in float (`-mfpu=fpv4-sp-d16`; the generated float
law with the bundle Makefile's `M4F_GEN_TUNE`, `-mtune=cortex-a8`, in every row but
`all_m4_tune`: see below). "est. cycles" is
the instruction-class model of the bundle's `tools/trace_mix.awk` applied to one
traced call (the trajectory's state at t = 10 s): **an estimate**, not a measurement
(zero wait states, no dual issue, no stall on a result dependency; `vdiv`/`vsqrt` 14
cycles in single precision, 30 in double).

The passes:

- `hoist_pointer_tests`: CasADi's C tests the argument (result) pointer for NULL at
  every entry it reads (writes); hoisted, each pointer is tested once.
- `share_trig`: the law takes tan and cos of each of its three angles; tan(x) becomes
  sin(x) / cos(x), so a libm tangent is replaced by a sine and a division.
- `share_reciprocals`: each divisor used more than once gets its reciprocal computed
  once; the divisions become multiplications. Fewer cycles (a division is 14-30
  cycles), about the same number of instructions.
- `larger_operand_first`: the C statements in Sethi-Ullman order (depth first from
  each output, the outputs with the larger expressions first, the operand with the
  larger subexpression first) instead of CasADi's;
  the same statements, so the same values bit for bit.
- `explicit_spills`: the double law's register allocation done in the C
  (`derive/c_spill.py`): at most {spill_registers} values in scalar variables
  (`SPILL_REGISTERS` of `derive/emission.py` when the study ran), the one used furthest
  ahead evicted into a `volatile` array read through one base pointer per 127 slots,
  so GCC neither spills on its own nor needs an `add` for a far slot. The same values
  bit for bit. Not applied to the float law: on the Cortex-M4F's 32 single registers it
  executed more instructions than GCC's own allocation.

The law is one basic block (its operations are the table's CasADi instructions), and
its d(alpha5)/dt by reverse-mode AD keeps the forward sweep's values alive until the
backward sweep reads them: a few hundred temporaries against 16 double or 32 single
registers, so most `vldr`/`vstr` are spills; on the Cortex-M7 the spill area is larger
than a `vldr` offset reaches and GCC adds an `add` per far access (the rows without
`explicit_spills`; with it neither happens). `all_no_sched1` compiles the generated
files with `-fno-schedule-insns` (via the bundle Makefile's `ARM_GEN_FLAGS`, not the
default): GCC's first scheduling pass reorders that block; without it the explicitly
spilled double law executes fewer instructions on the Cortex-M7 and the float law
more on the Cortex-M4F (compare with `all`). `all_gen_Os` compiles them at `-Os`
(which does not run that pass either; at `-Os` the compiled law executes more
divisions than the C writes: see its vdiv column). `all_m4_tune`
builds the float law at GCC's own Cortex-M4 tuning, which does not use `vmla.f32`
(multiply then add, each rounded, so the same values as `vmul.f32` + `vadd.f32`); the
bundle's default `M4F_GEN_TUNE=-mtune=cortex-a8` does, with the Cortex-M4's instruction
set (`-mcpu`). An instruction count is not a cycle count: the keys of `make bench` are
the `all` row, the bundle's default `-O2` build.
"""


def _f(x: float) -> str:
    return f"{x:,.0f}"


def _div(mix: dict) -> str:
    d = mix.get("divsqrt", {})
    return "{} / {} / {}".format(*(d.get(g, {}).get("vdiv", 0) for g in ("law", "domain", "api")))


def render(result: dict) -> str:
    rows = result["variants"]
    head = HEAD.replace("{spill_registers}", str(result.get("spill_registers", "?")))
    lines = [head, "## Instructions and estimated cycles per variant", "",
             "| variant | what | CasADi instructions | M7 f64: step (paper) | law alone "
             "| est. cycles | vdiv (law / domain / API) | M4F f32: step (paper) | law alone "
             "| est. cycles | vdiv (law / domain / API) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        cells = [r["variant"], r["what"], str(r["casadi_instructions"])]
        for s in ("m7_f64", "m4f_f32"):
            b = r["builds"][s]
            cells += [_f(b["step_validated_paper"]), _f(b["law_paper"]),
                      _f(b["traced"]["cycles_estimate"]), _div(b["traced"])]
        lines.append("| " + " | ".join(cells) + " |")
    committed = next(r for r in rows if r["variant"] == "all")
    lines += ["", "## Where the committed step goes (one traced call)", "",
              "| target | instructions | generated law | libm | domain function | API wrapper "
              "| vldr + vstr (whole call) |", "|---|---|---|---|---|---|---|"]
    for s, name in (("m7_f64", "Cortex-M7, double"), ("m4f_f32", "Cortex-M4F, float")):
        t = committed["builds"][s]["traced"]
        g, c = t["groups"], t["classes"]
        ls = c.get("fp load/store", {}).get("instructions", 0)
        lines.append(f"| {name} | {_f(t['instructions'])} | {_f(g.get('law', 0))} | "
                     f"{_f(g.get('libm', 0))} | {_f(g.get('domain', 0))} | {_f(g.get('api', 0))} | "
                     f"{_f(ls)} |")
    lines += ["", "Machine load during the study (1, 5, 15 min; it does not change an "
              "instruction count): " + ", ".join(f"{x:.1f}" for x in result["machine_load"]),
              "", "```json levers", json.dumps(result, indent=1, sort_keys=True), "```", ""]
    return "\n".join(lines)
