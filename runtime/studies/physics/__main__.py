"""``python -m runtime.studies.physics`` (``make physics``): the whole study.

Stages, in order: the agreement (Section V on MuJoCo and on the plant, with its
variants and halvings); the real-time factor (the law on the sweep's car, repeated
in this process before the pool starts); the sweep and the halving check of its
step (one pool); a lap of the CSV track on MuJoCo (the animations); the figures; the
full ``physics.json`` and the summary (``summary.json``, committed as
``results/physics.json`` by ``python -m docsgen refresh physics``), and with ``--docs``
the generated block of docs/physics.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import enum
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from runtime.sim.mujoco_car import CarOptions
from runtime.studies._json import clean
from runtime.studies.compare.cases import NOISE_SIGMA, TORQUE_LIMIT
from runtime.studies.physics import (
    agreement,
    controllers,
    convergence,
    figures,
    metrics,
    render,
    report,
    runner,
    scenarios,
    summary,
)
from runtime.studies.physics.loop import PhysicsCase, run_mujoco

#: The lap of the animation: the law (Section V's gains) on the CSV track at 3 m/s on
#: mu = 0.6, with the stop.
LAP = dict(controller=controllers.LAW, scenario="track", v1_ref=3.0, mu=0.6, beta_limit=0.6)
#: Repeats of the dedicated real-time measurement.
REALTIME_REPEAT = 5


def realtime(repeat: int = REALTIME_REPEAT, t_final: float = scenarios.T_FINAL) -> dict:
    """The compiled law on MuJoCo (Section V's car and start, mu = 1, the stop, the
    sweep's step and actuator limit), ``repeat`` runs in this process: CPU and wall
    real-time factors."""
    run = scenarios.Run("mujoco", controllers.LAW, "circle", 3.0, noise=False, mu=1.0,
                        beta_limit=scenarios.BETA_LIMIT)
    case = runner.physics_case(run, t_final=t_final)
    cpu, wall = [], []
    for _ in range(repeat):
        res = run_mujoco(case, lambda k: controllers.make(run.controller, k))
        if not res.completed:
            raise RuntimeError(f"real-time run did not complete: {res.reason}")
        cpu.append(res.t_end / res.cpu_s)
        wall.append(res.t_end / res.wall_s)
    return {"repeat": repeat, "t_final": t_final, "timestep": case.car.timestep,
            "cpu_median": statistics.median(cpu), "cpu_all": cpu,
            "wall_median": statistics.median(wall), "wall_all": wall,
            "loadavg": list(os.getloadavg()), "cores": len(os.sched_getaffinity(0))}


def lap(out: Path, render_gl: bool, log=print) -> dict:
    """A full lap of the CSV track on MuJoCo: the matplotlib top view, and MuJoCo's own
    frames where an offscreen GL context exists."""
    sc = scenarios.scenario(LAP["scenario"], LAP["v1_ref"])
    path = sc.path.path
    t_lap = round(path.length / LAP["v1_ref"] + 1.0, 3)
    run = scenarios.Run("mujoco", LAP["controller"], LAP["scenario"], LAP["v1_ref"],
                        noise=False, mu=LAP["mu"], beta_limit=LAP["beta_limit"])
    case = PhysicsCase(LAP["scenario"], sc, run.car(), t_final=t_lap, tau_max=run.tau_max)
    res = run_mujoco(case, lambda k: controllers.make(run.controller, k), qpos_every=200)
    s = np.linspace(0.0, path.length, 2000)
    xy = np.column_stack([np.asarray(a, dtype=float) for a in path.position(s)])
    D = res.data
    info = {"status": res.status, "reason": res.reason, "t_end": res.t_end,
            "length_m": path.length, **LAP,
            "d_max_after_10s": float(np.max(np.abs(D["d"][D["t"] >= 10.0])))
            if res.t_end > 10 else None, "realtime_factor": res.realtime_factor}
    title = (f"MuJoCo lap: the derived law on the CSV track, {LAP['v1_ref']:g} m/s, "
             f"mu = {LAP['mu']:g}, steering stop {LAP['beta_limit']:g} rad")
    gif = figures.lap_animation({**{k: D[k] for k in ("x", "y", "psi", "beta", "t", "d")},
                                 "title": title}, xy, out, sc.robot.l)
    info["matplotlib_gif"] = gif.name
    info["renderer"] = None
    if render_gl:
        backend = render.offscreen_gl()
        info["offscreen_gl"] = backend
        if backend is None:
            log("lap: no offscreen GL context (EGL/OSMesa): MuJoCo's renderer skipped")
        else:
            from runtime.sim.mujoco_car import MujocoCar

            car = MujocoCar(sc.robot, run.car())
            try:
                render.render_lap(car.xml, res.qpos, xy, out / "lap_mujoco.gif", backend)
                info["renderer"] = "lap_mujoco.gif"
            except (RuntimeError, OSError) as exc:
                info["renderer_error"] = str(exc)[-500:]
                log(f"lap: MuJoCo's renderer failed: {exc}")
    return info


def settings(names: Sequence[str], quick: bool) -> dict:
    import mujoco

    mus, speeds = (list(scenarios.MU), list(scenarios.SPEEDS))
    paths = list(scenarios.PATHS)
    if quick:
        paths, mus, speeds = ["circle"], [1.0, 0.3], [3.0]
    return {
        "controllers": list(names),
        "descriptions": {n: controllers.CONTROLLERS[n].description for n in names},
        "compiled_controllers": [n for n in names if controllers.CONTROLLERS[n].compiled],
        "scenarios": paths, "mu": mus, "speeds": speeds, "beta_limit": scenarios.BETA_LIMIT,
        "timestep": scenarios.TIMESTEP, "Ts": 1e-3, "t_final": scenarios.T_FINAL,
        "t_late": scenarios.T_LATE, "tau_max": list(TORQUE_LIMIT),
        "noise_sigma": list(NOISE_SIGMA),
        "d_tracking": metrics.D_TRACKING,
        "friction_needed": {p: {f"{v:g}": metrics.friction_needed(v, scenarios.curvature_max(p))
                                for v in speeds} for p in paths},
        "car": {k: (v.value if isinstance(v, enum.Enum) else v)
                for k, v in dataclasses.asdict(CarOptions()).items()},
        "mujoco": mujoco.__version__, "python": platform.python_version(),
        "loadavg": list(os.getloadavg()), "cores": len(os.sched_getaffinity(0)),
    }


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m runtime.studies.physics",
                                 description="The compiled law and its peers on a MuJoCo car.")
    ap.add_argument("--out", type=Path, default=Path("out/physics"))
    ap.add_argument("--quick", action="store_true",
                    help="the circle at mu 1 and 0.3, 3 m/s, a short agreement; no lap")
    ap.add_argument("--processes", type=int, default=min(2, len(os.sched_getaffinity(0))))
    ap.add_argument("--docs", type=Path, default=None,
                    help="also write the generated block of this Markdown file "
                         "(docs/physics.md; `python -m docsgen refresh physics` then "
                         "commits the summary as results/physics.json)")
    ap.add_argument("--no-render", action="store_true", help="skip MuJoCo's own renderer")
    ap.add_argument("--from-json", type=Path, default=None, metavar="PHYSICS_JSON",
                    help="run nothing: summarize and render an existing physics.json")
    args = ap.parse_args(argv)
    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    if args.from_json is not None:
        full = json.loads(args.from_json.read_text())
        publish(full, args.out, args.docs)
        return 0
    t0 = time.perf_counter()
    names = list(controllers.CONTROLLERS)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    st = settings(names, args.quick)
    log(f"physics: {len(names)} controllers {names}; load average {st['loadavg']}")
    agree = agreement.agreement(t_final=4.0 if args.quick else agreement.T_FINAL, log=log)
    log("physics: real-time factor of the law on MuJoCo")
    rt = realtime(repeat=1 if args.quick else REALTIME_REPEAT,
                  t_final=4.0 if args.quick else scenarios.T_FINAL)
    log(f"  {rt['cpu_median']:.1f}x (CPU), {rt['wall_median']:.1f}x (wall)")
    runs = scenarios.design(names, quick=args.quick)
    conv_runs, conv_steps = convergence.jobs(
        convergence.sample(paths=("circle",), mu=(1.0,), speeds=(3.0,)) if args.quick else None)
    log(f"physics: {len(runs)} runs of the sweep + {len(conv_runs)} of the halving check on "
        f"{args.processes} processes")
    all_rows = runner.run_all(runs + conv_runs, args.processes, log=log,
                              timesteps=[scenarios.TIMESTEP] * len(runs) + conv_steps)
    rows, conv_rows = all_rows[:len(runs)], all_rows[len(runs):]
    conv = convergence.halving(conv_runs, conv_rows)
    full = {"agreement": agree, "rows": rows, "convergence": conv, "realtime": rt,
            "settings": st}
    figs = [figures.agreement_figure(agree, out).name,
            figures.slip_figure(rows, st["scenarios"], names, st["speeds"], out).name]
    figs += [figures.sweep_figure(rows, sc, names, st["mu"], st["speeds"], out).name
             for sc in st["scenarios"]]
    if not args.quick:
        log("physics: a lap of the CSV track")
        full["lap"] = lap(out, render_gl=not args.no_render, log=log)
        figs += [full["lap"]["matplotlib_gif"]] + (
            [full["lap"]["renderer"]] if full["lap"].get("renderer") else [])
    full["figures"] = figs
    full["wall_s"] = time.perf_counter() - t0
    full = clean(full)
    (out / "physics.json").write_text(json.dumps(full, indent=1, allow_nan=False) + "\n")
    publish(full, out, args.docs)
    log(f"physics: wrote {out}/physics.json, summary.json, physics.md and {len(figs)} figures "
        f"in {full['wall_s']:.0f} s")
    return 0


def publish(full: dict, out: Path, docs: Path | None) -> None:
    """The summary and its Markdown from the full report: ``out/summary.json`` and
    ``out/physics.md``; with ``docs``, also the generated block of ``docs``."""
    out.mkdir(parents=True, exist_ok=True)
    small = clean(summary.summarize(full))
    small["lap"] = full.get("lap")
    text = json.dumps(small, indent=1, allow_nan=False) + "\n"
    (out / "summary.json").write_text(text)
    md = report.markdown(small)
    (out / "physics.md").write_text(md)
    if docs is not None:
        report.update_docs(docs, md)
    print(md)


if __name__ == "__main__":
    sys.exit(main())
