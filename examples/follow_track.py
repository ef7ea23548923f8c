"""Follow your own track for a full lap: a CSV of x, y points, the compiled closed loop, a plot.

    python examples/follow_track.py [--laps N] [--out DIR] [--rollout [--dt DT]]

The centre line is ``examples/data/track.csv`` (a closed loop with 1 cm of survey noise,
its last point a spacing short of the first; ``examples/data/make_track.py`` makes it),
as ``scenarios/csv_lap.toml`` reads it: a smoothing quintic spline (``SplinePath``,
smoothing 1 m, closed by ``closed = "auto"``), one lap (``laps = 1``).  The paper's
controller and robot follow it at 3 m/s on the reference integrator (CVODES on the table's interval
polynomials; ``--rollout``: the compiled fixed-step RK4 loop at ``--dt``, 20 us), and
the script prints max and RMS |d| and the torques after the transient and the wall
time, and writes ``track_xy.png`` and ``track_d.png``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from runtime.sim import load_scenario, paths, simulate  # noqa: E402
from runtime.sim.loop import world_pose  # noqa: E402
from runtime.sim.loop._diagnostics import TRANSIENT_BALL  # noqa: E402
from runtime.sim.rollout import CompiledRollout, RolloutCase  # noqa: E402

HERE = Path(__file__).resolve().parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--laps", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=Path("out/examples/follow_track"))
    ap.add_argument("--rollout", action="store_true",
                    help="run the compiled fixed-step RK4 loop instead of the reference")
    # 20 us: 10 us gives the same |d| and torques after the transient to 3 digits; at
    # 40 us the steering torque chatters at the tightest corner (R = 4.3 m, ~3 N m).
    ap.add_argument("--dt", type=float, default=2e-5,
                    help="--rollout's step [s] (default 20 us; halve it to see the "
                         "figures converge)")
    args = ap.parse_args()

    # scenarios/csv_lap.toml: the CSV centre line with `closed` left out ("auto" closes it:
    # its last point is a spacing short of the first) and `laps = 1`.
    t0 = time.perf_counter()
    sc = load_scenario(HERE.parent / "scenarios" / "csv_lap.toml")
    build = time.perf_counter() - t0
    track = sc.path.path
    info = track.describe()
    print(f"track: {info['points']} points, {track.length:.1f} m, {info['closed_why']}, "
          f"R = {track.R:.2f} m, max|curv'''| = {info['max_abs_curv'][3]:.3g} 1/m^4, fit "
          f"deviation from the points max {100 * info['fit_deviation_max']:.2f} cm, rms "
          f"{100 * info['fit_deviation_rms']:.2f} cm (built in {build:.2f} s)")
    v = sc.speed.v
    sc = sc.replace(integration=dict(laps=args.laps))
    if "NHTRACK_EXAMPLE_T" in os.environ:  # the tests run it short
        sc = sc.replace(integration=dict(t_final=float(os.environ["NHTRACK_EXAMPLE_T"])))
    t_lap = sc.integration.t_final
    t1 = time.perf_counter()
    if args.rollout:  # the compiled fixed-step RK4 loop (what a Monte Carlo batch runs)
        dt = args.dt
        sc = sc.replace(integration=dict(t_final=round(t_lap / dt) * dt, dt=dt, solver="rk4",
                                         record_interval=None))
        res = CompiledRollout().run(RolloutCase.from_scenario(sc))
        if not res.completed:
            raise SystemExit(f"the run stopped: {res.exit}")
        how = f"{len(res.t) - 1} compiled RK4 steps of {dt:g} s"
    else:  # the reference: CVODES on the table's interval polynomials (runtime.sim.engine)
        res = simulate(sc)
        if not res.ok:
            raise SystemExit(f"the run stopped: {res.reason}")
        how = f"{res.metadata['integrator']['steps']} CVODES steps"
    wall = time.perf_counter() - t1

    t, s, d, th = res.t, res["s"], res["d"], res["theta"]
    e = np.maximum(np.abs(d), np.abs(th))
    t_tr = 1.5 * t[np.argmax(e <= TRANSIENT_BALL)] if np.any(e <= TRANSIENT_BALL) else t[-1]
    late = t >= t_tr
    d_max, d_rms = float(np.max(np.abs(d[late]))), float(np.sqrt(np.mean(d[late] ** 2)))
    tau = [np.asarray(res[name]) for name in ("tau1", "tau2")]  # rollout: one fewer row
    tau_late = [np.max(np.abs(x[late[:len(x)]])) for x in tau]
    laps = (s[-1] - s[0]) / track.length
    print(f"{laps:.2f} laps in {t[-1]:.1f} s simulated, {how}, wall {wall:.2f} s")
    print(f"after the transient (t >= {t_tr:.2f} s): max |d| = {1000 * d_max:.2f} mm, "
          f"RMS |d| = {1000 * d_rms:.2f} mm, max |tau| = {tau_late[0]:.3g}, "
          f"{tau_late[1]:.3g} N m (whole run: {np.max(np.abs(tau[0])):.3g}, "
          f"{np.max(np.abs(tau[1])):.3g} N m)")

    args.out.mkdir(parents=True, exist_ok=True)
    every = max(1, len(t) // 20000)
    x, y, _ = world_pose(track, s[::every], d[::every], th[::every])
    px, py = track.position(np.linspace(0.0, track.length, 4000))
    fig, ax = plt.subplots(figsize=(7, 6.5))
    ax.plot(x, y, color="C0", lw=2.2, alpha=0.6, label="robot (point $P$)")
    ax.plot(px, py, color="k", lw=0.8, label="reference path (CSV, smoothed)")
    raw = paths.read_points_csv(HERE / "data" / "track.csv")
    ax.plot(raw[::40, 0], raw[::40, 1], ".", ms=2, color="0.5", label="CSV points (every 40th)")
    ax.plot(x[0], y[0], "o", color="C3", label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("$X$ [m]")
    ax.set_ylabel("$Y$ [m]")
    ax.set_title(f"{track.length:.0f} m track, {laps:.2f} laps at {v:g} m/s")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / "track_xy.png", dpi=150)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t[::every], 1000 * d[::every], lw=1.0)
    ax.axvline(t_tr, color="0.5", ls="--", lw=0.8, label=f"end of transient ({t_tr:.2f} s)")
    ax.set_ylim(-5 * 1000 * d_max, 5 * 1000 * d_max)
    ax.set_xlabel("time $t$ [s]")
    ax.set_ylabel("$d$ [mm]")
    ax.set_title(f"Offset from the track: max $|d|$ = {1000 * d_max:.1f} mm after the transient")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / "track_d.png", dpi=150)
    plt.close(fig)
    print(f"wrote {args.out}/track_xy.png, track_d.png")


if __name__ == "__main__":
    main()
