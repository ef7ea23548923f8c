"""Per-call cost of the controller from Python, against the C kernel itself.

``python -m bench.call_overhead`` prints, in one run, the median per-call time of

* ``kernel.run()``: the low-level entry point (preallocated arrays, trigger only;
  the domain guard runs in C), and ``kernel()`` which also returns the status;
* ``Controller.evaluate``: the convenience call (sequences in, named fields out);
* ``casadi.Function.__call__`` with ``DM`` arguments, on the same compiled law
  (``casadi.external``) and on the serialized SX function;
* the fall-back kernel (the SX function through ``Function.buffer()``);
* the generated C called from a C loop (a small harness compiled here), at the
  same fixed point and over the batch's random points;
* ``Controller.batch`` in ns per point at N = 100000, 1 thread and all cores.

Each figure is the median over ``repeat`` blocks of the mean per call in a block.
:func:`measure` returns them as a dict (for ``make bench``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import tempfile
import timeit
from pathlib import Path

import casadi as ca
import numpy as np

from runtime import Backend, Controller, ControllerParams, HFunction
from runtime.control import artifacts, build, default_threads, load_compiled, random_inputs

# The paper's initial state (Section V) with a moving robot, on the ccw circle R = 5.
FIXED_POINT = {"q": (0.0, 1.0, -0.7328, -0.041), "v": (0.5, 0.1), "est": (0.91, 2.0, 0.0, 0.0),
               "ref": (3.0, 0.0), "path": (0.2, 0.0, 0.0, 0.0)}

_HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "nhtrack_layout.h"

#define CTRL_ENTRY(key, fn) fn,
static int (*const controllers[])(const casadi_real**, casadi_real**, casadi_int*,
                                  casadi_real*, int) = {NHT_FOR_EACH_CONTROLLER(CTRL_ENTRY)};
static const int in_size[NHT_N_IN] = NHT_IN_SIZES;
static const int out_size[NHT_N_OUT] = NHT_OUT_SIZES;

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}
static int cmp(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

/* argv: points-file which repeat calls_per_block.  The file holds n (as a
 * double), then p and Ts, then n rows of the per-call inputs q v est ref path. */
int main(int argc, char** argv) {
  FILE* f = fopen(argv[1], "rb");
  int which = atoi(argv[2]), repeat = atoi(argv[3]);
  long calls = atol(argv[4]), n, j, c;
  double hdr, out[NHT_N_OUT_TOTAL], *x, *block, sink = 0;
  double fixed[256];
  const casadi_real* arg[NHT_SZ_ARG];
  casadi_real* res[NHT_SZ_RES];
  casadi_int iw[NHT_SZ_IW];
  casadi_real w[NHT_SZ_W];
  int i, r, p_size = in_size[NHT_N_IN - 2], row = 0, off;
  if (!f || fread(&hdr, sizeof hdr, 1, f) != 1) return 2;
  n = (long)hdr;
  for (i = 0; i < NHT_N_IN - 2; ++i) row += in_size[i];
  if (fread(fixed, sizeof(double), p_size + 1, f) != (size_t)(p_size + 1)) return 2;
  x = malloc(sizeof(double) * n * row);
  block = malloc(sizeof(double) * repeat);
  if (fread(x, sizeof(double), n * row, f) != (size_t)(n * row)) return 2;
  arg[NHT_N_IN - 2] = fixed;
  arg[NHT_N_IN - 1] = fixed + p_size;
  for (i = 0, off = 0; i < NHT_N_OUT; off += out_size[i++]) res[i] = out + off;
  for (r = 0; r < repeat; ++r) {
    double t0 = now();
    for (c = 0, j = 0; c < calls; ++c) {
      const double* pt = x + j * row;
      for (i = 0, off = 0; i < NHT_N_IN - 2; off += in_size[i++]) arg[i] = pt + off;
      controllers[which](arg, res, iw, w, 0);
      sink += out[0];
      if (++j == n) j = 0;
    }
    block[r] = (now() - t0) / calls * 1e9;
  }
  qsort(block, repeat, sizeof(double), cmp);
  printf("%.3f %g\n", block[repeat / 2], sink);
  return 0;
}
"""


def _median_per_call(fn, number: int, repeat: int) -> float:
    """Median over ``repeat`` blocks of the mean seconds per call."""
    return statistics.median(t / number for t in timeit.repeat(fn, number=number, repeat=repeat))


def _c_kernel_ns(h: HFunction, p: np.ndarray, points: np.ndarray, calls: int,
                 repeat: int) -> float:
    """Median ns per call of the generated law in a C loop over ``points`` (rows)."""
    lay = artifacts.layout()
    sources = build.controller_sources()
    compiler = build.find_compiler()
    flags = [f for f in build.FLAGS if f not in ("-shared", "-fPIC")]
    with tempfile.TemporaryDirectory(prefix="nhtrack-bench-") as tmp:
        d = Path(tmp)
        for name, data in sources.files.items():
            (d / name).write_bytes(data)
        (d / "harness.c").write_text(_HARNESS)
        units = [str(d / u) for u in sources.units if u != build.GUARD_SOURCE]
        exe = d / "harness"
        subprocess.run([*compiler.argv, *flags, "-I", str(d), "-o", str(exe), str(d / "harness.c"),
                        *units, *build.LIBS], check=True, capture_output=True)
        blob = np.concatenate([[len(points)], p, [0.0], points.ravel()])
        (d / "points.bin").write_bytes(blob.astype(np.float64).tobytes())
        which = list(lay.controllers).index(h.value)
        out = subprocess.run([str(exe), str(d / "points.bin"), str(which), str(repeat),
                              str(calls)], check=True, capture_output=True, text=True).stdout
    return float(out.split()[0])


def measure(n_batch: int = 100_000, repeat: int = 15, h: HFunction = HFunction.TAN,
            cache_dir=None, seed: int = 0) -> dict[str, float]:
    """Run every timing once; returns medians (``*_us`` per call, ``*_ns`` per point)."""
    params = ControllerParams.paper()
    ctrl = Controller(params, h, backend=Backend.COMPILED, cache_dir=cache_dir)
    kernel = ctrl.kernel()
    for name, value in FIXED_POINT.items():
        getattr(kernel, name)[:] = value
    if kernel() != 0:
        raise RuntimeError(f"fixed point fails the guard: {kernel.error()}")
    res: dict[str, float] = {}
    res["kernel_run_us"] = _median_per_call(kernel.run, 100_000, repeat) * 1e6
    res["kernel_call_us"] = _median_per_call(kernel, 100_000, repeat) * 1e6
    args = tuple(FIXED_POINT.values())
    res["evaluate_us"] = _median_per_call(lambda: ctrl.evaluate(*args), 20_000, repeat) * 1e6

    lay = artifacts.layout()
    name = lay.controllers[h.value]
    p = params.to_vector()
    dm_args = [ca.DM(v) for v in args] + [ca.DM(p), ca.DM(0.0)]
    external = ca.external(name, str(load_compiled(cache_dir).library.path))
    res["casadi_external_call_dm_us"] = _median_per_call(
        lambda: external(*dm_args), 2_000, repeat) * 1e6
    sx = artifacts.casadi_function(name)
    res["casadi_sx_call_dm_us"] = _median_per_call(lambda: sx(*dm_args), 2_000, repeat) * 1e6
    fallback = Controller(params, h, backend=Backend.CASADI).kernel()
    for key, value in FIXED_POINT.items():
        getattr(fallback, key)[:] = value
    res["casadi_fallback_kernel_us"] = _median_per_call(fallback.run, 2_000, repeat) * 1e6

    fixed = np.concatenate([np.asarray(v, dtype=float) for v in args])[None, :]
    res["c_kernel_fixed_ns"] = _c_kernel_ns(h, p, fixed, 200_000, repeat)
    pts = random_inputs(params, n_batch, np.random.default_rng(seed))
    rows = np.hstack([pts[g] for g in ("q", "v", "est", "ref", "path")])
    res["c_kernel_random_ns"] = _c_kernel_ns(h, p, rows, n_batch, repeat)
    batch_repeat = max(3, repeat // 3)
    res["batch_ns_per_point"] = _median_per_call(
        lambda: ctrl.batch(**pts, threads=1), 1, batch_repeat) / n_batch * 1e9
    threads = default_threads()
    res["threads"] = float(threads)
    res["batch_all_cores_ns_per_point"] = _median_per_call(
        lambda: ctrl.batch(**pts, threads=threads), 1, batch_repeat) / n_batch * 1e9
    res["batch_over_c_kernel"] = res["batch_ns_per_point"] / res["c_kernel_random_ns"]
    res["kernel_run_overhead_us"] = res["kernel_run_us"] - res["c_kernel_fixed_ns"] / 1e3
    res["n_batch"] = float(n_batch)
    return res


def report(res: dict[str, float]) -> str:
    """The measurements as a table."""
    rows = [
        ("kernel.run() (low-level, trigger only)", res["kernel_run_us"], "us"),
        ("  of which call overhead (minus C kernel)", res["kernel_run_overhead_us"], "us"),
        ("kernel() (trigger + status)", res["kernel_call_us"], "us"),
        ("Controller.evaluate (named fields)", res["evaluate_us"], "us"),
        ("casadi external Function.__call__(DM)", res["casadi_external_call_dm_us"], "us"),
        ("casadi SX Function.__call__(DM)", res["casadi_sx_call_dm_us"], "us"),
        ("fall-back kernel (SX via buffer)", res["casadi_fallback_kernel_us"], "us"),
        ("C kernel from a C loop, fixed point", res["c_kernel_fixed_ns"], "ns"),
        ("C kernel from a C loop, batch points", res["c_kernel_random_ns"], "ns"),
        (f"batch, N={int(res['n_batch'])}, 1 thread", res["batch_ns_per_point"], "ns/point"),
        (f"batch, N={int(res['n_batch'])}, {int(res['threads'])} threads",
         res["batch_all_cores_ns_per_point"], "ns/point"),
        ("batch (1 thread) / C kernel per point", res["batch_over_c_kernel"], "x"),
    ]
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"{label:<{width}}  {value:9.3f} {unit}" for label, value, unit in rows)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-batch", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--h", choices=[m.value for m in HFunction], default=HFunction.TAN.value)
    ap.add_argument("--json", type=Path, help="also write the results to this file")
    args = ap.parse_args(argv)
    res = measure(args.n_batch, args.repeat, HFunction(args.h))
    print(f"median per call, h = {args.h} ({int(res['threads'])} cores available)")
    print(report(res))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
