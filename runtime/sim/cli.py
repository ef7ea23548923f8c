"""Command line: ``python -m runtime.sim paper --out out/paper`` or ``... run FILE.toml``.

Writes to ``--out``: the figures (``fig2_d.png`` ... ``fig7_xy.png``, ``torques.png``),
``summary.json`` (final errors, estimate ranges, torque peaks, timing),
``result.npz`` (every time series; ``--csv`` adds ``result.csv``) and, with
``--animate``, ``animation.gif``.  Exit status 0 when the run completed, 1 when
it stopped early (domain error, ...; the outputs are still written), 2 for a bad
scenario file or option.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from runtime.sim.scenario import Frame, Scenario, load_scenario


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="nhtrack-sim", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--out", type=Path, required=True, help="output directory")
    common.add_argument("--animate", action="store_true", help="also write animation.gif")
    common.add_argument("--csv", action="store_true", help="also write result.csv")
    common.add_argument("--no-progress", action="store_true", help="no progress bar")
    common.add_argument("--dt", type=float, help="override integration.dt [s]")
    common.add_argument("--t-final", type=float, help="override integration.t_final [s]")
    common.add_argument("--frame", choices=[f.value for f in Frame],
                        help="override integration.frame")
    sub.add_parser("paper", parents=[common], help="Section V of the paper")
    run = sub.add_parser("run", parents=[common], help="a scenario TOML file")
    run.add_argument("scenario", type=Path, help="scenario file (see scenarios/*.toml)")
    return p


def _scenario(args) -> Scenario:
    sc = Scenario.paper() if args.command == "paper" else load_scenario(args.scenario)
    changes = {}
    if args.dt is not None:
        changes["dt"] = args.dt
        changes["record_interval"] = None  # re-derived from the new step
    if args.t_final is not None:
        changes["t_final"] = args.t_final
    if args.frame is not None:
        changes["frame"] = args.frame
    return sc.replace(integration=changes) if changes else sc


def run(args) -> int:
    # Imported here so that `--help` and scenario errors do not load casadi/matplotlib.
    from runtime.sim import figures
    from runtime.sim.loop import simulate

    start = time.perf_counter()
    try:
        sc = _scenario(args)
    except (ValueError, OSError) as exc:
        print(f"nhtrack-sim: {exc}", file=sys.stderr)
        return 2
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    result = simulate(sc, progress=not args.no_progress)
    sim_wall = time.perf_counter() - start
    result.save(out / "result.npz")
    if args.csv:
        result.save(out / "result.csv")
    files = figures.paper_figures(result, sc.path.path, out) if len(result) > 1 else {}
    if args.animate and len(result) > 1:
        files["animation"] = figures.animate(result, sc.path.path, out / "animation.gif")
    summary = result.summary()
    summary["stiffness"] = result.metadata.get("stiffness", {})
    summary["files"] = sorted(p.name for p in files.values())
    summary["simulation_wall_time_s"] = sim_wall
    summary["wall_time_total_s"] = time.perf_counter() - start
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")

    fin = summary["final"]
    print(f"{sc.name}: {result.status.value} at t = {summary['t_final']:.6g} s, "
          f"{summary['steps']} RK4 steps of {sc.integration.dt:g} s "
          f"({summary['steps_per_s']:.3g} steps/s)")
    print(f"  final d = {fin['d']:.3e} m, theta = {fin['theta']:.3e} rad, "
          f"beta = {fin['beta']:.4g} rad, v1 - v1* = {fin['v1_error']:.3e} m/s")
    print(f"  bhat in [{summary['bhat']['min']:.4g}, {summary['bhat']['max']:.4g}], "
          f"chat in [{summary['chat']['min']:.4g}, {summary['chat']['max']:.4g}], "
          f"|tau| max = [{summary['tau_max_abs'][0]:.4g}, {summary['tau_max_abs'][1]:.4g}] N m")
    print(f"  wrote {out}/ ({', '.join(summary['files'] + ['summary.json', 'result.npz'])}) "
          f"in {summary['wall_time_total_s']:.1f} s")
    stiff = summary["stiffness"]
    if stiff and not stiff.get("resolved", True):
        step, limit = (("Ts", stiff["zoh_Ts_limit"]) if "zoh_Ts_limit" in stiff
                       else ("dt", stiff["rk4_dt_limit"]))
        value = sc.integration.Ts if step == "Ts" else sc.integration.dt
        print(f"nhtrack-sim: warning: {step} = {value:g} s does not resolve the robust term's "
              f"boundary layer (rate ~{stiff['rate_estimate']:.3g} 1/s over the second half of "
              f"the run, needs {step} < {limit:.2g} s): the torques chatter; see "
              "docs/simulation.md",
              file=sys.stderr)
    if not result.ok:
        print(f"nhtrack-sim: the run stopped early: {result.reason}", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m runtime.sim`` and the ``nhtrack-sim`` script."""
    args = _parser().parse_args(argv)
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
