"""Where a compiled rollout step goes: controller, plant, the rest (timing and callgrind).

A C harness links the generated rollout, controller and plant C and, on the
paper's scenario (ZOH, dt = 1 ms):

1. runs the rollout step ``rollout_step_zoh`` for N steps (recording states and
   torques) -- ns per step;
2. calls the controller alone (``nhtrack_controller``, Ts = dt) at the recorded
   states -- ns per call, the kernel along the real trajectory;
3. calls ``plant_path`` four times per recorded state (the RK4 stages) -- ns per step.

Step minus controller minus plant is the rest: the domain margins, the RK4
arithmetic, the curvature family and the copies between the MX call nodes.
Under ``valgrind --tool=callgrind`` (if installed) the same three loops give
instruction counts, which do not depend on the machine's load.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from runtime import ControllerParams
from runtime.control import artifacts, build
from runtime.sim.plant import RobotParams

_HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "nhtrack_controller.h"
#include "nhtrack_plant.h"
#include "nhtrack_rollout.h"

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}
static double P[23] = {P_VALUES};
static double TH[6] = {TH_VALUES};
static double COEF[3] = {0.2, 0.0, 1.0}, REF[2] = {3.0, 0.0}, DT = 1e-3;
static double W[8192];
static casadi_int IW[64];

__attribute__((noinline)) static void step_loop(long n, double* xs, double* tau) {
  const double* arg[64];
  double* res[64];
  double mg[16];
  long k;
  arg[1] = P; arg[2] = TH; arg[3] = COEF; arg[4] = REF; arg[5] = &DT;
  for (k = 0; k < n; ++k) {
    arg[0] = xs + 8 * k;
    res[0] = xs + 8 * (k + 1); res[1] = tau + 2 * k; res[2] = mg; res[3] = 0;
    rollout_step_zoh(arg, res, IW, W, 0);
  }
}
__attribute__((noinline)) static double ctrl_loop(long n, const double* xs) {
  const double* arg[64];
  double* res[64];
  double out[32], path[4] = {0.2, 0, 0, 0}, sink = 0;
  long k;
  arg[3] = REF; arg[4] = path; arg[5] = P; arg[6] = &DT;
  res[0] = out; res[1] = out + 2; res[2] = out + 4; res[3] = out + 6;
  for (k = 0; k < n; ++k) {
    arg[0] = xs + 8 * k; arg[1] = xs + 8 * k + 4; arg[2] = xs + 8 * k + 6;
    nhtrack_controller(arg, res, IW, W, 0);
    sink += out[0];
  }
  return sink;
}
__attribute__((noinline)) static double plant_loop(long n, const double* xs, const double* tau) {
  const double* arg[64];
  double* res[64];
  double qd[4], vd[2], zero[2] = {0, 0}, curv = 0.2, sink = 0;
  long k;
  int j;
  arg[2] = zero; arg[3] = zero; arg[4] = &curv; arg[5] = TH;
  res[0] = qd; res[1] = vd;
  for (k = 0; k < n; ++k)
    for (j = 0; j < 4; ++j) {
      arg[0] = xs + 8 * k; arg[1] = xs + 8 * k + 4; arg[2] = tau + 2 * k;
      plant_path(arg, res, IW, W, 0);
      sink += vd[0];
    }
  return sink;
}
static int cmp(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}
int main(int argc, char** argv) {
  long n = atol(argv[1]);
  int repeat = atoi(argv[2]), r;
  double *xs = malloc(sizeof(double) * 8 * (n + 1)), *tau = malloc(sizeof(double) * 2 * n);
  double *t_step = malloc(sizeof(double) * repeat), *t_ctrl = malloc(sizeof(double) * repeat),
         *t_plant = malloc(sizeof(double) * repeat), sink = 0, t0;
  const double x0[8] = {0, 1, -0.7328, -0.041, 0, 0, 0.91, 2};
  for (r = 0; r < repeat; ++r) {
    int i;
    for (i = 0; i < 8; ++i) xs[i] = x0[i];
    t0 = now(); step_loop(n, xs, tau); t_step[r] = (now() - t0) / n * 1e9;
    t0 = now(); sink += ctrl_loop(n, xs); t_ctrl[r] = (now() - t0) / n * 1e9;
    t0 = now(); sink += plant_loop(n, xs, tau); t_plant[r] = (now() - t0) / n * 1e9;
  }
  qsort(t_step, repeat, sizeof(double), cmp);
  qsort(t_ctrl, repeat, sizeof(double), cmp);
  qsort(t_plant, repeat, sizeof(double), cmp);
  printf("%.3f %.3f %.3f %.9g %g\n", t_step[repeat / 2], t_ctrl[repeat / 2],
         t_plant[repeat / 2], xs[8 * n + 1], sink);
  return 0;
}
"""

_SOURCES = ("nhtrack_controller.c", "nhtrack_plant.c", "nhtrack_rollout.c")


def _build(d: Path) -> Path:
    for name in _SOURCES:
        (d / name).write_bytes(artifacts.read_bytes(name))
        h = name.replace(".c", ".h")
        (d / h).write_bytes(artifacts.read_bytes(h))
    p = ", ".join(repr(float(x)) for x in ControllerParams.paper().to_vector())
    th = ", ".join(repr(float(x)) for x in RobotParams.paper().as_vector())
    (d / "harness.c").write_text(_HARNESS.replace("P_VALUES", p).replace("TH_VALUES", th))
    flags = [f for f in build.FLAGS if f not in ("-shared", "-fPIC")]
    exe = d / "harness"
    subprocess.run([*build.find_compiler().argv, *flags, "-g", "-I", str(d), "-o", str(exe),
                    str(d / "harness.c"), *[str(d / s) for s in _SOURCES], *build.LIBS],
                   check=True, capture_output=True)
    return exe


def _callgrind(exe: Path, d: Path, n: int) -> dict[str, float] | None:
    """Instructions per step of the three loops (None without valgrind)."""
    if shutil.which("valgrind") is None:
        return None
    out = d / "callgrind.out"
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(exe),
                    str(n), "1"], check=True, capture_output=True)
    text = subprocess.run(["callgrind_annotate", "--inclusive=yes", str(out)], check=True,
                          capture_output=True, text=True).stdout
    counts = {}
    for name in ("step_loop", "ctrl_loop", "plant_loop"):
        m = re.search(r"^\s*([\d,]+)\s.*\b" + name + r"\b", text, re.M)
        if m:
            counts[name] = int(m.group(1).replace(",", "")) / n
    return counts


def measure(n: int = 20_000, repeat: int = 15, callgrind_steps: int = 2_000) -> dict:
    """Timing medians (ns) and, with valgrind, instructions per step."""
    with tempfile.TemporaryDirectory(prefix="nhtrack-rollout-prof-") as tmp:
        d = Path(tmp)
        exe = _build(d)
        fields = subprocess.run([str(exe), str(n), str(repeat)], check=True,
                                capture_output=True, text=True).stdout.split()
        step, ctrl, plant = (float(x) for x in fields[:3])
        res = {"step_ns": step, "controller_ns": ctrl, "plant_4x_ns": plant,
               "rest_ns": step - ctrl - plant, "controller_share": ctrl / step,
               "final_d": float(fields[3])}
        ir = _callgrind(exe, d, callgrind_steps)
        if ir:
            res["instructions_per_step"] = ir.get("step_loop")
            res["controller_instructions"] = ir.get("ctrl_loop")
            res["plant_4x_instructions"] = ir.get("plant_loop")
            if ir.get("step_loop") and ir.get("ctrl_loop"):
                res["controller_instruction_share"] = ir["ctrl_loop"] / ir["step_loop"]
    return res
