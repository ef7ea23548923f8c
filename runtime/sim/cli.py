"""Command line of the simulator: ``python -m runtime.sim`` (or ``nhtrack-sim``).

  python -m runtime.sim paper                        Section V of the paper -> out/paper/
  python -m runtime.sim run scenarios/sinusoidal.toml   a scenario file -> out/sinusoidal/

Writes to the output folder (default out/<scenario name>/): the figures, summary.json
(status, final errors, estimate ranges, torque peaks, step resolution, timing),
result.npz (every time series; --csv adds result.csv) and, with --animate,
animation.gif.

Exit status: 0 the run completed with a step that resolves it; 1 it stopped early
(left the domain, ...; the outputs are still written); 2 a mistake in the scenario
file or an option (one line per problem, nothing written); 3 it completed, but the
integration step does not resolve the robust term (continuous mode: the torques are
a numerical artefact; summary.json says which step would).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from runtime._version import __version__
from runtime.control.params import LawVariant
from runtime.sim.result import TIMING_KEYS
from runtime.sim.scenario import Frame, Mode, Scenario, Solver, load_scenario

EXIT_OK, EXIT_STOPPED, EXIT_INPUT, EXIT_UNRESOLVED = 0, 1, 2, 3
FORMATS = ("png", "pdf", "svg")


def _parser() -> argparse.ArgumentParser:
    doc = __doc__.replace("``", "").split("\n\n")
    p = argparse.ArgumentParser(prog="nhtrack-sim", description="\n\n".join(doc[:3]),
                                epilog=doc[3], formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--version", action="version", version=f"nhtrack {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="{paper,run}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--out", type=Path,
                        help="output folder (default: out/<scenario name>/; created, never "
                             "a file)")
    common.add_argument("--format", choices=FORMATS, default="png",
                        help="figure file format (default png)")
    common.add_argument("--dpi", type=int, default=150, help="figure resolution (default 150)")
    common.add_argument("--animate", action="store_true", help="also write animation.gif")
    common.add_argument("--csv", action="store_true", help="also write result.csv")
    common.add_argument("--no-progress", action="store_true", help="no progress bar")
    common.add_argument("--dt", type=float, help="override integration.dt [s]")
    common.add_argument("--t-final", type=float, help="override integration.t_final [s]")
    common.add_argument("--laps", type=float,
                        help="override the horizon: this many laps of a closed path at the "
                             "reference speed")
    common.add_argument("--frame", choices=[f.value for f in Frame],
                        help="override integration.frame")
    common.add_argument("--solver", choices=[s.value for s in Solver],
                        help="override integration.solver (cvodes: the reference)")
    common.add_argument("--rtol", type=float, help="override integration.rtol (cvodes/idas)")
    common.add_argument("--atol", type=float, help="override integration.atol (cvodes/idas)")
    common.add_argument("--variant", choices=[v.value for v in LawVariant],
                        help="override the Step 4 law variant (controller.variant)")
    sub.add_parser("paper", parents=[common], help="Section V of the paper",
                   description="Section V of the paper: circle R = 5 m at 3 m/s, 20 s.")
    run = sub.add_parser("run", parents=[common], help="a scenario TOML file",
                         description="Run a scenario TOML file (see scenarios/*.toml and "
                                     "docs/simulation.md).")
    run.add_argument("scenario", type=Path, help="scenario file (see scenarios/*.toml)")
    return p


def _scenario(args) -> Scenario:
    sc = Scenario.paper() if args.command == "paper" else load_scenario(args.scenario)
    changes = {}
    if args.dt is not None:
        changes["dt"] = args.dt
        changes["record_interval"] = None  # re-derived from the new step
    if args.t_final is not None and args.laps is not None:
        raise ValueError("--t-final and --laps: give one of them")
    if args.t_final is not None:
        changes["t_final"] = args.t_final
    if args.laps is not None:
        changes["laps"] = args.laps
    for key in ("frame", "solver", "rtol", "atol"):
        if getattr(args, key) is not None:
            changes[key] = getattr(args, key)
    if args.variant is not None:
        sc = sc.replace(controller=sc.controller.with_variant(args.variant))
    return sc.replace(integration=changes) if changes else sc


def _fail(message: str) -> int:
    for line in str(message).splitlines() or [""]:
        print(f"nhtrack-sim: {line}", file=sys.stderr)
    return EXIT_INPUT


def _out_dir(args, sc: Scenario) -> Path:
    out = Path("out") / sc.name if args.out is None else args.out
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: is a file, not a folder; give a folder (it is "
                         "created if missing)")
    for parent in out.parents:
        if parent.exists() and not parent.is_dir():
            raise ValueError(f"--out {out}: {parent} is a file, not a folder")
    return out


def run(args) -> int:
    start = time.perf_counter()
    try:
        if args.dpi <= 0:
            raise ValueError(f"--dpi {args.dpi}: must be > 0")
        sc = _scenario(args)
        out = _out_dir(args, sc)
    except (ValueError, OSError) as exc:
        return _fail(str(exc))
    # Imported here so that `--help` and scenario errors do not load casadi/matplotlib.
    from runtime.sim import figures
    from runtime.sim.loop import simulate

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return _fail(f"--out {out}: cannot create the folder ({exc.strerror})")
    print(path_line(sc), flush=True)
    result = simulate(sc, progress=not args.no_progress)
    t_fig = time.perf_counter()
    result.save(out / "result.npz")
    if args.csv:
        result.save(out / "result.csv")
    files = figures.write_figures(result, sc.path.path, out, fmt=args.format, dpi=args.dpi)
    if args.animate and len(result) > 1:
        files["animation"] = figures.animate(result, sc.path.path, out / "animation.gif")
    summary = result.summary()
    summary["files"] = sorted(p.name for p in files.values())
    summary["timing"]["figures_s"] = time.perf_counter() - t_fig
    summary["timing"]["command_s"] = time.perf_counter() - start
    summary["timing"]["what"] = {k: v for k, v in TIMING_KEYS.items() if k in summary["timing"]}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    _report(sc, result, summary, out)

    if not result.ok:
        print(f"nhtrack-sim: the run stopped early: {result.reason}", file=sys.stderr)
        return EXIT_STOPPED
    stiff = summary["stiffness"]
    if stiff.get("resolved") is False:
        limit = stiff["step_limit"]
        value = stiff["step_value"]
        if sc.integration.mode is Mode.SAMPLED:
            # The held torque chatters on the robot itself: a property of the loop, not of
            # the integration.
            print(f"nhtrack-sim: warning: Ts = {value:g} s is above the robust term's "
                  f"limit Ts < {limit:.2g} s (rate ~{stiff['rate_estimate']:.3g} 1/s after the "
                  "transient): the sampled-data torques chatter", file=sys.stderr)
            return EXIT_OK
        print(f"nhtrack-sim: unresolved: dt = {value:g} s does not resolve the robust term "
              f"(rate ~{stiff['rate_estimate']:.3g} 1/s after the transient, at t = "
              f"{stiff['t_chi_max']:.3g} s; needs dt < {limit:.2g} s): the torques are a "
              "numerical artefact; set a smaller integration.dt or leave it out (automatic)",
              file=sys.stderr)
        return EXIT_UNRESOLVED
    return EXIT_OK


def _report(sc: Scenario, result, summary: dict, out: Path) -> None:
    fin = summary["final"]
    integ = summary.get("integrator", {})
    if integ.get("name", Solver.RK4.value) == Solver.RK4.value:
        auto = " (automatic)" if sc.integration.dt_auto else ""
        how = (f"{summary['steps']} RK4 steps of "
               f"{result.metadata.get('dt', sc.integration.dt):g} s{auto} "
               f"({_num(summary['timing']['steps_per_s'], '.3g')} steps/s)")
        if integ.get("why"):
            how += f" (not cvodes: {integ['why']})"
    else:
        how = (f"{integ['name']} rtol {integ['rtol']:g} atol {integ['atol']:g}, "
               f"{integ['steps']} steps, {integ['rhs_evaluations']} RHS evaluations")
    print(f"{sc.name}: {result.status.value} at t = {_num(summary['t_final'])} s, {how}, "
          f"{summary['samples']} samples")
    if summary["samples"]:
        print(f"  final d = {_num(fin['d'], '.3e')} m, theta = {_num(fin['theta'], '.3e')} rad, "
              f"beta = {_num(fin['beta'], '.4g')} rad, "
              f"v1 - v1* = {_num(fin['v1_error'], '.3e')} m/s")
        print(f"  bhat in [{_num(summary['bhat']['min'], '.4g')}, "
              f"{_num(summary['bhat']['max'], '.4g')}], chat in "
              f"[{_num(summary['chat']['min'], '.4g')}, {_num(summary['chat']['max'], '.4g')}], "
              f"|tau| max = [{_num(summary['tau_max_abs'][0], '.4g')}, "
              f"{_num(summary['tau_max_abs'][1], '.4g')}] N m")
    stiff = summary["stiffness"]
    if stiff and not stiff.get("assessable", True):
        print(f"  step resolution not assessed: {stiff['why']}")
    print(f"  wrote {out}/ ({', '.join(summary['files'] + ['summary.json', 'result.npz'])}) "
          f"in {summary['timing']['command_s']:.1f} s")


def path_line(sc: Scenario) -> str:
    """The path as the run will follow it, printed before the run: kind, length, open or
    closed (and why, for a user's line), the tightest radius, the fit's deviation."""
    d = sc.path.describe()
    length = "unbounded" if d["length"] == float("inf") else f"{d['length']:.6g} m"
    radius = "no curvature" if d["R"] == float("inf") else f"tightest radius {d['R']:.4g} m"
    if d.get("kind") != "spline":
        return (f"path: {d['kind']}, {length}, {'closed' if d['closed'] else 'open'}, "
                f"{radius}")
    x, y = d["R_at_xy"]
    limit = ("no limit" if d["deviation_limit"] is None
             else f"limit {d['deviation_limit']:.3g} m, {d['deviation_limit_why']}")
    ignored = d.get("csv", {}).get("columns_ignored")
    cols = f"; columns ignored: {', '.join(ignored)}" if ignored else ""
    return (f"path: {d['points']} points, {length}, {d['closed_why']}\n"
            f"  {radius} at s = {d['R_at_s']:.4g} m (x, y = {x:.4g}, {y:.4g}), fit deviation "
            f"max {d['fit_deviation_max']:.3g} m, rms {d['fit_deviation_rms']:.3g} m ({limit}), "
            f"smoothing {d['smoothing']:g} m{cols}")


def _num(x, fmt: str = ".6g") -> str:
    return x if isinstance(x, str) else ("-" if x is None else format(x, fmt))


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m runtime.sim`` and the ``nhtrack-sim`` script."""
    args = _parser().parse_args(argv)
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
