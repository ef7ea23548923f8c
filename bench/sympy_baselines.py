"""The same control law the natural ways without CasADi: ``sympy.ccode`` and NumPy.

Both baselines start from the derivation's SymPy expressions
(``derive.controller.build_controller``: Steps 1-4, the torque law, the update
laws and their sampled form, every diagnostic) and compute the same 25 outputs
as the generated kernel.  The only part with no SymPy expression is
d(alpha5)/dt and d(Psi11)/dt inside chi, which the generated code takes by
CasADi AD (``sympy.diff`` of alpha5 itself does not finish, see NOTES).  Here it
is forward-mode differentiation *by SymPy*: one ``sympy.cse`` over all
outputs, then ``sympy.diff`` of each CSE'd piece that alpha5 and Psi11 depend
on, chained along the two directions q_dot(b_l), q_dot(b_u) (the chain rule
over the CSE sequence: the derivative of a small piece is cheap).  The result
is a straight-line program of assignments:

* ``ccode``: each assignment printed by ``sympy.ccode`` (C99) into one C
  function, compiled with the runtime's flags and called from a C loop;
* NumPy: the same program through ``sympy.lambdify(..., "numpy")`` (its
  ``cse`` hook receives the program), called per point with Python floats.

:func:`check` evaluates both at a point and compares them with the generated
kernel (they must agree: same law).
"""

from __future__ import annotations

import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

from runtime.control import artifacts, build

_HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "nhtrack_controller.h"
void nht_sympy_law(const double* in, double* out);
static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}
static int cmp(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}
static const int in_size[] = NHT_IN_SIZES;
static const int out_size[] = NHT_OUT_SIZES;
/* argv: n_in, then the inputs, then repeat and calls per block.  Blocks of the
 * sympy.ccode law and of the generated kernel alternate, so that both see the
 * same machine load.  Prints both medians (ns per call), then the ccode
 * law's outputs at that point. */
int main(int argc, char** argv) {
  int n_in = atoi(argv[1]), i, r, repeat, off;
  long c, calls;
  double in[64], out[64], out_k[64], sink = 0, *block_s, *block_k;
  const double* arg[NHT_SZ_ARG];
  double* res[NHT_SZ_RES];
  casadi_int iw[NHT_SZ_IW + 1];
  double w[NHT_SZ_W + 1];
  for (i = 0; i < n_in; ++i) in[i] = atof(argv[2 + i]);
  repeat = atoi(argv[2 + n_in]);
  calls = atol(argv[3 + n_in]);
  block_s = malloc(sizeof(double) * repeat);
  block_k = malloc(sizeof(double) * repeat);
  for (i = 0, off = 0; i < (int)(sizeof in_size / sizeof *in_size); off += in_size[i++])
    arg[i] = in + off;
  for (i = 0, off = 0; i < (int)(sizeof out_size / sizeof *out_size); off += out_size[i++])
    res[i] = out_k + off;
  for (r = 0; r < repeat; ++r) {
    double t0 = now();
    for (c = 0; c < calls; ++c) {
      in[0] += 1e-300; /* keep the call in the loop */
      nht_sympy_law(in, out);
      sink += out[0];
    }
    block_s[r] = (now() - t0) / calls * 1e9;
    t0 = now();
    for (c = 0; c < calls; ++c) {
      in[0] += 1e-300;
      NHT_KERNEL(arg, res, iw, w, 0);
      sink += out_k[0];
    }
    block_k[r] = (now() - t0) / calls * 1e9;
  }
  qsort(block_s, repeat, sizeof(double), cmp);
  qsort(block_k, repeat, sizeof(double), cmp);
  printf("%.3f %.3f %g\n", block_s[repeat / 2], block_k[repeat / 2], sink);
  for (i = 0; i < NHT_N_OUT; ++i) printf("%.17g\n", out[i]);
  return 0;
}
"""


@dataclass(frozen=True)
class Program:
    """A straight-line program: assignments in order, then the outputs."""

    args: tuple[sp.Symbol, ...]  # flat inputs in the kernel's order (q v est ref path p Ts)
    assignments: tuple[tuple[sp.Symbol, sp.Expr], ...]
    outputs: tuple[sp.Expr, ...]  # tau, est_dot, est_next, diag (manifest order)
    build_s: float
    n_ops: int  # sympy.count_ops over the program


def _depends(expr: sp.Expr, syms: set) -> bool:
    return bool(expr.free_symbols & syms)


def law_program() -> Program:
    """The paper's law (tan h, derived Lambda) as a SymPy straight-line program."""
    from derive.backstepping import bhat, v1r
    from derive.config import CONTROLLER_PARAMS, DeriveConfig, v1, v2
    from derive.controller import Ts, build_controller, diag_expressions, law_expressions
    from derive.model import CURV_ORDER, beta, curv, curv_syms, d, s, theta
    from derive.step4 import b_l, b_u, chat, eta_dot_bound, psi_dot_bound, v1r_dot, what

    t0 = time.perf_counter()
    cfg = DeriveConfig()
    b = build_controller(cfg)
    bs, tl = b.backstepping, b.torque_law
    subs = {sp.Derivative(curv, (s, k)): curv_syms[k] for k in range(CURV_ORDER, 0, -1)}
    subs[curv] = curv_syms[0]
    placeholder_exprs = tl.placeholders

    def plain(e):
        # xreplace matches whole Derivative nodes before their curv(s); subs, or
        # re-evaluating the rebuilt Min/Max nodes, would take minutes here.
        with sp.evaluate(False):
            # The law's placeholders inlined first (their expressions use curv too).
            return sp.sympify(e).xreplace(placeholder_exprs).xreplace(subs)

    diag = diag_expressions(bs, tl)
    law = law_expressions(tl)
    outputs = [*law["tau"], *law["est_dot"], *law["est_next"], *diag.values()]
    # Psi11 and (10) as printed (whose rate chi's bound uses) join the CSE so that
    # their pieces are shared with the law.
    extra = [tl.Psi11, tl.bhat_dot_printed]
    exprs = [plain(e) for e in outputs + extra]
    repl, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"))
    placeholders = {eta_dot_bound, psi_dot_bound}
    # A: pieces free of the placeholders (alpha5, Psi11, u1, bhat_dot live here),
    # B: the rest, which need the AD part first.
    tainted = set(placeholders)
    part_a, part_b = [], []
    for sym, e in repl:
        if _depends(e, tainted):
            tainted.add(sym)
            part_b.append((sym, e))
        else:
            part_a.append((sym, e))
    n_out = len(outputs)
    alpha5_red = reduced[n_out - len(diag) + list(diag).index("alpha5")]
    u1_red = reduced[n_out - len(diag) + list(diag).index("u1")]
    psi_red = reduced[n_out]
    bhat_dot_red = reduced[n_out + 1]
    for e in (alpha5_red, psi_red, u1_red, bhat_dot_red):
        assert not _depends(e, tainted)

    # Forward-mode AD over the CSE'd pieces along q_dot(b) for b in {b_l, b_u}
    # (the generated kernel's derive.controller._alpha5_and_psi_rates).
    xvars = (d, theta, beta, bhat, v1r, curv_syms[0], curv_syms[1], curv_syms[2])
    kd = 1 - curv_syms[0] * d
    chain: list[tuple[sp.Symbol, sp.Expr]] = []
    names = sp.numbered_symbols("ad")
    needed: set = set()
    for e in (alpha5_red, psi_red):
        needed |= e.free_symbols
    for sym, e in reversed(part_a):
        if sym in needed:
            needed |= e.free_symbols
    rates = []
    for bb in (b_l, b_u):
        theta_dot = -curv_syms[0] * u1_red + bb * u1_red * kd * sp.tan(beta) / sp.cos(theta)
        x_dot = (u1_red * kd * sp.tan(theta), theta_dot, v2, bhat_dot_red, v1r_dot,
                 curv_syms[1] * u1_red, curv_syms[2] * u1_red, curv_syms[3] * u1_red)
        tangent: dict[sp.Symbol, sp.Expr] = {}
        for x, xd in zip(xvars, x_dot, strict=True):
            t = next(names)
            chain.append((t, xd))
            tangent[x] = t

        def directional(e, tangent=tangent):
            return sp.Add(*[sp.diff(e, f) * tangent[f] for f in e.free_symbols
                            if f in tangent])

        for sym, e in part_a:
            if sym not in needed:
                continue
            de = directional(e)
            if de != 0:
                t = next(names)
                chain.append((t, de))
                tangent[sym] = t
        rates.append((directional(alpha5_red), directional(psi_red)))
    a5_dot = sp.Max(sp.Abs(rates[0][0]), sp.Abs(rates[1][0]))
    psi_dot = sp.Max(sp.Abs(rates[0][1]), sp.Abs(rates[1][1]))
    chain.append((eta_dot_bound, sp.sqrt(v1r_dot**2 + a5_dot**2)))
    chain.append((psi_dot_bound, psi_dot))

    assignments = tuple(part_a + chain + part_b)
    args = (s, d, theta, beta, v1, v2, bhat, chat, *what, v1r, v1r_dot, *curv_syms,
            *CONTROLLER_PARAMS, *cfg.bounds.params, Ts)
    program_free = set()
    for _, e in assignments:
        program_free |= e.free_symbols
    defined = {sym for sym, _ in assignments}
    missing = program_free - defined - set(args)
    if missing:
        raise RuntimeError(f"program has undeclared symbols {missing}")
    n_ops = sum(sp.count_ops(e) for _, e in assignments) + sum(
        sp.count_ops(e) for e in reduced[:n_out])
    return Program(args, assignments, tuple(reduced[:n_out]), time.perf_counter() - t0, n_ops)


def c_source(prog: Program) -> str:
    """One C function ``nht_sympy_law(in, out)`` printed by ``sympy.ccode``."""
    lines = ["#include <math.h>", "void nht_sympy_law(const double* in, double* out) {"]
    for i, a in enumerate(prog.args):
        lines.append(f"  const double {sp.ccode(a)} = in[{i}];")
    for sym, e in prog.assignments:
        lines.append(f"  const double {sp.ccode(sym)} = {sp.ccode(e, standard='C99')};")
    for i, e in enumerate(prog.outputs):
        lines.append(f"  out[{i}] = {sp.ccode(e, standard='C99')};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def ccode_kernel_ns(prog: Program, point: np.ndarray, repeat: int = 15,
                    calls: int = 200_000) -> dict:
    """The ccode law and the generated kernel from one C loop, blocks interleaved.

    Returns the median ns per call of each (``ccode_ns``, ``kernel_ns``), the
    ccode law's outputs at ``point`` and its compile time.
    """
    lay = artifacts.layout()
    name = lay.controllers["tan"]
    fn = artifacts.manifest()["functions"][name]
    compiler = build.find_compiler()
    flags = [f for f in build.FLAGS if f not in ("-shared", "-fPIC")]

    def arr(values) -> str:
        return "{" + ", ".join(str(int(v)) for v in values) + "}"

    defs = [f"-DNHT_N_OUT={len(prog.outputs)}", f"-DNHT_KERNEL={name}",
            f"-DNHT_IN_SIZES={arr(e['size'] for e in fn['inputs'])}",
            f"-DNHT_OUT_SIZES={arr(e['size'] for e in fn['outputs'])}",
            f"-DNHT_SZ_ARG={name}_SZ_ARG", f"-DNHT_SZ_RES={name}_SZ_RES",
            f"-DNHT_SZ_IW={name}_SZ_IW", f"-DNHT_SZ_W={name}_SZ_W"]
    c_file = fn["c_file"]
    with tempfile.TemporaryDirectory(prefix="nhtrack-ccode-") as tmp:
        dd = Path(tmp)
        (dd / "law.c").write_text(c_source(prog))
        (dd / "main.c").write_text(_HARNESS)
        for f in (c_file, c_file.replace(".c", ".h")):
            (dd / f).write_bytes(artifacts.read_bytes(f))
        exe = dd / "law"
        t0 = time.perf_counter()
        subprocess.run([*compiler.argv, *flags, "-c", "-o", str(dd / "law.o"),
                        str(dd / "law.c")], check=True, capture_output=True)
        compile_s = time.perf_counter() - t0
        subprocess.run([*compiler.argv, *flags, *defs, "-I", str(dd), "-o", str(exe),
                        str(dd / "main.c"), str(dd / "law.o"), str(dd / c_file), *build.LIBS],
                       check=True, capture_output=True)
        args = [str(exe), str(len(point)), *[repr(float(x)) for x in point], str(repeat),
                str(calls)]
        lines = subprocess.run(args, check=True, capture_output=True, text=True).stdout.split()
    return {"ccode_ns": float(lines[0]), "kernel_ns": float(lines[1]),
            "outputs": np.array([float(x) for x in lines[3:]]), "compile_s": compile_s}


def numpy_function(prog: Program):
    """``sympy.lambdify`` of the program to NumPy (flat float arguments, tuple out)."""
    assignments = list(prog.assignments)
    outputs = list(prog.outputs)
    return sp.lambdify(prog.args, outputs, modules="numpy",
                       cse=lambda _exprs: (assignments, outputs))
