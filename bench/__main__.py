"""``make bench``: every layer of nhtrack timed side by side in one run.

``python -m bench --out out/bench`` writes ``bench.json`` (each figure a median
over repeated runs, the issue's targets with pass/miss, the machine, the tool
versions and the compiler flags) and prints a table.  See ``docs/performance.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
import timeit
from pathlib import Path

import numpy as np

from bench import (
    call_overhead,
    derive_time,
    mcu,
    physics,
    rollout_profile,
    sympy_baselines,
    user_path,
)
from bench import engine as engine_bench
from runtime import ControllerParams
from runtime.control import build

PAPER_DT = 1e-3


def _median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def machine() -> dict:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    return {"cpu": cpu, "cores": os.cpu_count(), "cores_available": len(os.sched_getaffinity(0)),
            "platform": platform.platform(), "loadavg_at_start": list(load)}


def versions() -> dict:
    import casadi
    import sympy

    out = {"python": sys.version.split()[0], "numpy": np.__version__,
           "casadi": casadi.__version__, "sympy": sympy.__version__}
    try:
        import dask
        import distributed

        out["dask"], out["distributed"] = dask.__version__, distributed.__version__
    except ImportError:
        pass
    try:
        out["cc"] = build.find_compiler().version.splitlines()[0]
    except build.BuildError as exc:
        out["cc"] = f"unavailable: {exc}"
    return out


def bench_sympy(repeat: int) -> dict:
    prog = sympy_baselines.law_program()
    p = ControllerParams.paper().to_vector()
    point = np.concatenate([np.concatenate([np.asarray(v, float)
                                            for v in call_overhead.FIXED_POINT.values()]),
                            p, [0.0]])
    paired = sympy_baselines.ccode_kernel_ns(prog, point, repeat=repeat)
    ns, out_c, compile_s = paired["ccode_ns"], paired["outputs"], paired["compile_s"]
    f = sympy_baselines.numpy_function(prog)
    args = tuple(float(x) for x in point)
    out_np = np.array(f(*args), dtype=float)
    us = statistics.median(t / 200 for t in timeit.repeat(lambda: f(*args), number=200,
                                                          repeat=repeat)) * 1e6
    # The generated kernel at the same point: the baselines must be the same law.
    from runtime import Controller

    k = Controller(ControllerParams.paper()).kernel()
    for name, value in call_overhead.FIXED_POINT.items():
        getattr(k, name)[:] = value
    k()
    ref = np.concatenate([k.tau, k.est_dot, k.est_next, k.diag])
    scale = np.maximum(np.abs(ref), 1e-12)
    return {"kernel_sympy_ccode_ns": ns, "kernel_paired_ns": paired["kernel_ns"],
            "numpy_reference_us": us,
            "sympy_program_build_s": prog.build_s, "sympy_program_ops": prog.n_ops,
            "sympy_program_assignments": len(prog.assignments),
            "sympy_ccode_compile_s": compile_s,
            "sympy_ccode_max_rel_diff": float(np.max(np.abs(out_c - ref) / scale)),
            "numpy_reference_max_rel_diff": float(np.max(np.abs(out_np - ref) / scale))}


def bench_rollout(repeat: int) -> dict:
    from runtime.sim.rollout import CompiledRollout, RolloutCase, Scheme, Workspace

    runner = CompiledRollout()
    ws = Workspace()
    res = {}
    for key, case in (
            ("rollout_compiled_steps_per_s", RolloutCase.paper(scheme=Scheme.ZOH, dt=PAPER_DT)),
            ("rollout_compiled_diag_steps_per_s", None),
            ("rollout_continuous_1e-4_steps_per_s",
             RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=1e-4, t_final=2.0)),
            ("rollout_continuous_1ms_steps_per_s",
             RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=PAPER_DT))):
        diag = case is None
        case = RolloutCase.paper() if diag else case
        runner.run(case, workspace=ws, diag=diag)  # warm up (and grow the workspace)
        t = _median_time(lambda c=case, g=diag: runner.run(c, workspace=ws, diag=g), repeat)
        res[key] = case.n_steps / t
    out = runner.run(RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=PAPER_DT))
    res["rollout_continuous_1ms_peak_abs_tau"] = float(np.abs(out.tau).max())
    ref = runner.run(RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=1e-4))
    res["rollout_continuous_1e-4_peak_abs_tau"] = float(np.abs(ref.tau).max())
    return res


def bench_python_loop(repeat: int) -> dict:
    """runtime.sim.loop on the paper's scenario, sampled data at 1 kHz (dt = Ts = 1 ms)."""
    try:
        from runtime.sim.loop import simulate
        from runtime.sim.scenario import Frame, Mode, Scenario
    except ImportError as exc:
        return {"loop_python_steps_per_s": None, "loop_python_note": f"unavailable: {exc}"}
    res = {}
    for key, frame in (("loop_python_steps_per_s", Frame.WORLD),
                       ("loop_python_path_frame_steps_per_s", Frame.PATH)):
        sc = Scenario.paper(t_final=2.0, dt=PAPER_DT, frame=frame).replace(
            integration=dict(mode=Mode.SAMPLED, Ts=PAPER_DT, record_interval=PAPER_DT))
        simulate(sc)
        runs = [simulate(sc) for _ in range(repeat)]
        if not all(run.ok for run in runs):
            raise RuntimeError(f"runtime.sim.loop failed: {runs[0].reason}")
        res[key] = statistics.median(run.metadata["steps_per_s"] for run in runs)
    # What the compiled calls of one step cost from Python: 1 controller + 4 plant
    # evaluations (the rest of a step is the interpreter).
    from runtime import Controller
    from runtime.sim.plant import Plant, RobotParams

    k = Controller(ControllerParams.paper()).kernel()
    for name, value in call_overhead.FIXED_POINT.items():
        getattr(k, name)[:] = value
    pk = Plant(RobotParams.paper()).kernel("plant_world")
    pk["x"][:] = (4.0, 0.0, 0.84, -0.041, 0.5, 0.1)
    med = statistics.median
    ctrl_us = med(t / 20_000 for t in timeit.repeat(k.run, number=20_000, repeat=repeat)) * 1e6
    plant_us = med(t / 20_000 for t in timeit.repeat(pk.run, number=20_000, repeat=repeat)) * 1e6
    step_us = 1e6 / res["loop_python_steps_per_s"]
    res["loop_python_profile"] = {
        "step_us": step_us, "controller_call_us": ctrl_us, "plant_call_us": plant_us,
        "compiled_calls_us": ctrl_us + 4 * plant_us,
        "compiled_share": (ctrl_us + 4 * plant_us) / step_us,
        "steps_per_s_if_only_compiled_calls": 1e6 / (ctrl_us + 4 * plant_us)}
    return res


def bench_sim(repeat: int, reference_s: float) -> dict:
    """The compiled RK4 at 20 us on Section V (the old reference) against the reference
    integrator's ``reference_s`` (bench/engine.py), and the 1 km lap (333 s simulated)."""
    from runtime import Controller
    from runtime.sim.loop import simulate
    from runtime.sim.rollout import CompiledRollout, RolloutCase, Scheme
    from runtime.sim.scenario import load_scenario

    res = {"sim_section_v_s": reference_s}
    runner = CompiledRollout()
    case = RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=2e-5)
    runner.run(case)
    res["sim_rk4_20us_s"] = _median_time(lambda: runner.run(case), max(1, repeat // 3))
    res["sim_rk4_over_reference"] = res["sim_rk4_20us_s"] / res["sim_section_v_s"]
    lap = load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "lap_1km.toml")
    lap_ctrl = Controller(lap.controller)
    out = simulate(lap, controller=lap_ctrl)
    if not out.ok:
        raise RuntimeError(f"the 1 km lap failed: {out.reason}")
    res["sim_lap_1km_s"] = _median_time(lambda: simulate(lap, controller=lap_ctrl),
                                        max(1, repeat // 3))
    res["sim_lap_1km_steps"] = out.metadata["integrator"]["steps"]
    return res


def bench_monte_carlo(repeat: int) -> dict:
    from runtime.studies.montecarlo import run_batch, sample_cases

    cases = sample_cases(1000, seed=0)
    walls, last = [], None
    for _ in range(repeat):
        last = run_batch(cases, progress=False)
        walls.append(last.wall_s)
    agg = last.aggregate()
    return {"monte_carlo_1000_s": statistics.median(walls),
            "monte_carlo_executor": last.executor,
            "monte_carlo_completed": agg["completed"],
            "monte_carlo_steps_per_s": 1000 * 20_000 / statistics.median(walls)}


TARGETS = (
    # Both from one C loop with interleaved blocks (the same machine load).
    ("kernel_ns <= 1.0 x kernel_sympy_ccode_ns (paired)",
     lambda r: r["kernel_paired_ns"] / r["kernel_sympy_ccode_ns"], "<=", 1.0),
    ("kernel_ns >= 100x faster than numpy_reference_us",
     lambda r: r["numpy_reference_us"] * 1e3 / r["kernel_ns"], ">=", 100.0),
    ("python_call_us <= 1.0", lambda r: r["python_call_us"], "<=", 1.0),
    # Same inputs on both sides: the batch's random points, also timed in a C loop.
    ("batch_ns_per_point <= 1.5 x kernel_ns (same points)",
     lambda r: r["batch_ns_per_point"] / r["kernel_random_points_ns"], "<=", 1.5),
    ("rollout_compiled_steps_per_s >= 1e6", lambda r: r["rollout_compiled_steps_per_s"],
     ">=", 1e6),
    ("loop_python_steps_per_s >= 1e5", lambda r: r["loop_python_steps_per_s"], ">=", 1e5),
    ("monte_carlo_1000_s <= 10", lambda r: r["monte_carlo_1000_s"], "<=", 10.0),
    ("derive_s <= 10", lambda r: r["derive_s"], "<=", 10.0),
    *mcu.BENCH_TARGETS,
    ("sim_section_v_s <= 0.5", lambda r: r["sim_section_v_s"], "<=", 0.5),
    ("sim_lap_1km_s <= 2", lambda r: r["sim_lap_1km_s"], "<=", 2.0),
    ("path_csv_5000_cold_build_s <= 1", lambda r: r["path_csv_5000_cold_build_s"], "<=", 1.0),
    ("path_csv_5000_peak_mb <= 100", lambda r: r["path_csv_5000_peak_mb"], "<=", 100.0),
    ("path_7km_table_mb <= 200", lambda r: r["path_7km_table_mb"], "<=", 200.0),
    # The world-frame projection on the CSV track against the built-in numerical paths.
    ("path_csv_projection_vs_builtin >= 0.8", lambda r: r["path_csv_projection_vs_builtin"],
     ">=", 0.8),
    # The 1 kHz loop with the compiled law on the MuJoCo car, CPU time of one process.
    ("mujoco_law_realtime_factor >= 50", lambda r: r["mujoco_law_realtime_factor"], ">=", 50.0),
) + engine_bench.TARGETS


def evaluate_targets(r: dict) -> list[dict]:
    out = []
    for name, value, op, bound in TARGETS:
        try:
            v = float(value(r))
        except (TypeError, KeyError, ZeroDivisionError):
            out.append({"target": name, "value": None, "pass": False})
            continue
        ok = v <= bound if op == "<=" else v >= bound
        out.append({"target": name, "value": v, "bound": bound, "op": op, "pass": ok,
                    "margin": v / bound})
    return out


def table(r: dict) -> str:
    rows = [
        ("derive_s", "s", "warm `make derive` (python -m derive, wall)"),
        *mcu.TABLE_ROWS,
        ("kernel_ns", "ns", "generated law, C loop, paper's initial state"),
        ("kernel_random_points_ns", "ns", "  the same over the batch's random points"),
        ("kernel_sympy_ccode_ns", "ns", "sympy.ccode of the same law, C loop"),
        ("kernel_paired_ns", "ns", "  generated law in the same loop, interleaved"),
        ("numpy_reference_us", "us", "lambdify(numpy, cse) of the same law"),
        ("python_call_us", "us", "Kernel.run() from Python"),
        ("evaluate_us", "us", "Controller.evaluate (named fields)"),
        ("casadi_call_us", "us", "casadi Function.__call__(DM), same .so"),
        ("batch_ns_per_point", "ns", "Controller.batch N=1e5, 1 thread"),
        ("batch_all_cores_ns_per_point", "ns", "Controller.batch N=1e5, all cores"),
        ("loop_python_steps_per_s", "1/s", "runtime.sim.loop, ZOH 1 kHz, world frame"),
        ("loop_python_path_frame_steps_per_s", "1/s", "runtime.sim.loop, path frame"),
        ("rollout_compiled_steps_per_s", "1/s", "compiled rollout, ZOH dt=1 ms"),
        ("rollout_compiled_diag_steps_per_s", "1/s", "  the same, recording diag"),
        ("rollout_continuous_1e-4_steps_per_s", "1/s", "compiled rollout, continuous 0.1 ms"),
        ("rollout_continuous_1ms_steps_per_s", "1/s", "compiled rollout, continuous 1 ms"),
        ("monte_carlo_1000_s", "s", "1000 runs x 20 s ZOH 1 ms, sampled robots"),
        ("sim_section_v_s", "s", "Section V 20 s, reference (CVODES), no figures"),
        ("sim_rk4_20us_s", "s", "  the same, compiled RK4 at 20 us"),
        ("sim_rk4_over_reference", "x", "  ratio RK4 / reference"),
        ("sim_lap_1km_s", "s", "1 km lap at 3 m/s (333 s simulated), reference"),
        ("path_csv_5000_cold_build_s", "s", "SplinePath of 5,000 closed points, cold"),
        ("path_csv_5000_build_s", "s", "  built again (imports done)"),
        ("path_csv_5000_peak_mb", "MB", "  its peak memory (tracemalloc)"),
        ("path_7km_table_mb", "MB", "table of a 7 km closed path"),
        ("path_csv_projection_vs_builtin", "x", "world-frame RK4 rate, CSV / built-in paths"),
        ("sim_csv_lap_s", "s", "CSV track lap (87.6 s simulated), reference"),
        ("mujoco_law_realtime_factor", "x", "law at 1 kHz on the MuJoCo car, sim / CPU time"),
        ("mujoco_law_realtime_factor_wall", "x", "  the same against the wall clock"),
        ("mujoco_step_us", "us", "  one mj_step of the car (0.5 ms), CPU"),
        ("mujoco_loop_overhead_us", "us", "  the rest of a 1 ms period (law, sensors, ...)"),
        *engine_bench.ROWS,
    ]
    prof = r.get("rollout_profile", {})
    lines = [f"{'key':<38} {'value':>12}  what", "-" * 90]
    for key, unit, what in rows:
        v = r.get(key)
        text = "n/a" if v is None else (f"{v:,.0f}" if unit in ("1/s", "instr", "cycles")
                                         else f"{v:.3f}")
        lines.append(f"{key:<38} {text:>12} {unit:<4} {what}")
    if prof:
        lines.append(f"{'rollout step breakdown (C loop)':<38} step {prof['step_ns']:.0f} ns = "
                     f"controller {prof['controller_ns']:.0f} + plant x4 "
                     f"{prof['plant_4x_ns']:.0f} + rest {prof['rest_ns']:.0f}")
    lines.append("")
    lines.append("targets:")
    for t in r["targets"]:
        v = "n/a" if t["value"] is None else f"{t['value']:.4g}"
        lines.append(f"  [{'PASS' if t['pass'] else 'MISS'}] {t['target']:<52} value {v}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/bench"))
    ap.add_argument("--repeat", type=int, default=15, help="repeats of the short timings")
    ap.add_argument("--slow-repeat", type=int, default=3,
                    help="repeats of the long timings (derive, Monte Carlo, Python loop)")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    r: dict = {"machine": machine(), "versions": versions(),
               "compiler_flags": list(build.FLAGS), "libs": list(build.LIBS),
               "repeat": args.repeat, "slow_repeat": args.slow_repeat}

    def stage(name, fn):
        t0 = time.perf_counter()
        print(f"bench: {name} ...", file=sys.stderr, flush=True)
        out = fn()
        print(f"bench: {name} done in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        return out

    r.update(stage("derive", lambda: derive_time.measure(args.slow_repeat)))
    r.update(stage("mcu", mcu.measure))
    co = stage("call overhead", lambda: call_overhead.measure(n_batch=100_000,
                                                              repeat=args.repeat))
    r["call_overhead"] = co
    r["kernel_ns"] = co["c_kernel_fixed_ns"]
    r["kernel_random_points_ns"] = co["c_kernel_random_ns"]
    r["python_call_us"] = co["kernel_run_us"]
    r["evaluate_us"] = co["evaluate_us"]
    r["casadi_call_us"] = co["casadi_external_call_dm_us"]
    r["batch_ns_per_point"] = co["batch_ns_per_point"]
    r["batch_all_cores_ns_per_point"] = co["batch_all_cores_ns_per_point"]
    r.update(stage("sympy baselines", lambda: bench_sympy(args.repeat)))
    r.update(stage("python loop", lambda: bench_python_loop(args.slow_repeat)))
    r.update(stage("compiled rollout", lambda: bench_rollout(args.repeat)))
    r.update(stage("reference integrator", lambda: engine_bench.measure(args.slow_repeat)))
    r.update(stage("simulation engine", lambda: bench_sim(args.slow_repeat,
                                                          r["sim_section_v_s"])))
    r["rollout_profile"] = stage("rollout profile", lambda: rollout_profile.measure(
        repeat=args.repeat))
    r.update(stage("user path", lambda: user_path.measure(args.slow_repeat)))
    r.update(stage("monte carlo", lambda: bench_monte_carlo(args.slow_repeat)))
    r.update(stage("mujoco car", lambda: physics.measure(args.slow_repeat)))
    r["targets"] = evaluate_targets(r)
    r["bench_wall_s"] = time.perf_counter() - t_start
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench.json").write_text(json.dumps(r, indent=1, sort_keys=True) + "\n")
    print(table(r))
    print(f"\nwrote {args.out / 'bench.json'} in {r['bench_wall_s']:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
