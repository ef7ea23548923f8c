"""A user's own path in ``make bench``: building it, projecting on it, a lap on it.

- ``path_csv_5000_cold_build_s``: a 5,000-point closed ``SplinePath`` (the smoothing
  spline and its table) built first thing in a fresh interpreter (SciPy's import
  included); ``path_csv_5000_build_s`` / ``path_csv_5000_peak_mb``: the same built
  again, its time and tracemalloc peak.
- ``path_7km_table_mb``: the table of a 7 km closed path (its geometry in memory).
- ``loop_world_rk4_steps_per_s``: the Python RK4 loop in the world frame (four
  projections of the pose per step) on the circle (closed form), the sinusoidal
  path and the waypoints (the built-in numerical paths) and the CSV track;
  ``path_csv_projection_vs_builtin`` is the CSV track's rate over the slower of the
  two built-in numerical ones.
- ``sim_csv_lap_s``: a full lap of the CSV track (87.6 s simulated) on the reference
  integrator, and its steps.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_COLD = """
import time
from runtime.sim import paths
pts = paths.sample_track(5000, 40.0)
t0 = time.perf_counter()
paths.SplinePath(pts, closed=True)
print(time.perf_counter() - t0)
"""


def measure(repeat: int) -> dict:
    from runtime.sim import paths
    from runtime.sim.loop import simulate
    from runtime.sim.scenario import Frame, Scenario, load_scenario

    res: dict = {}
    # Cold: a fresh interpreter's first build, SciPy's import (~0.2 s) included.
    cold = [float(subprocess.run([sys.executable, "-c", _COLD], cwd=ROOT, check=True,
                                 capture_output=True, text=True).stdout)
            for _ in range(repeat)]
    res["path_csv_5000_cold_build_s"] = statistics.median(cold)
    pts = paths.sample_track(5000, 40.0)
    paths.SplinePath(pts, closed=True)  # imports done: the rest is the build itself
    walls, peaks = [], []
    for _ in range(repeat):
        tracemalloc.start()
        t0 = time.perf_counter()
        paths.SplinePath(pts, closed=True)
        walls.append(time.perf_counter() - t0)
        peaks.append(tracemalloc.get_traced_memory()[1] / 1e6)
        tracemalloc.stop()
    res["path_csv_5000_build_s"] = statistics.median(walls)  # under tracemalloc
    res["path_csv_5000_peak_mb"] = max(peaks)
    long = paths.SplinePath(paths.sample_track(5000, 1080.0), closed=True, min_radius=0.5,
                           # a table size: 5,000 points 1.4 m apart on a 1 m bend leave
                           # the fit 0.5 m off at the dent, beyond the default limit
                           max_deviation=None)
    res["path_7km_length_m"] = long.length
    res["path_7km_table_mb"] = long.nbytes / 1e6

    scenarios = ROOT / "scenarios"
    track = load_scenario(scenarios / "csv_track.toml")
    cases = {"circle": Scenario.paper(), "sinusoidal": load_scenario(scenarios / "sinusoidal.toml"),
             "waypoints": load_scenario(scenarios / "waypoints.toml"), "csv_track": track}
    rates = {}
    for name, sc in cases.items():
        sc = sc.replace(integration=dict(t_final=0.5, dt=2e-5, frame=Frame.WORLD, solver="rk4",
                                         record_interval=1e-3))
        simulate(sc)  # warm up: compiled kernels, the path's tables
        rates[name] = statistics.median(simulate(sc).metadata["steps_per_s"]
                                        for _ in range(repeat))
    res["loop_world_rk4_steps_per_s"] = rates
    res["path_csv_projection_vs_builtin"] = rates["csv_track"] / min(rates["sinusoidal"],
                                                                    rates["waypoints"])
    lap = track.replace(integration=dict(t_final=round(track.path.path.length / 3.0 + 1.0, 3)))
    out = simulate(lap)
    if not out.ok:
        raise RuntimeError(f"the CSV lap failed: {out.reason}")
    res["sim_csv_lap_steps"] = out.metadata["integrator"]["steps"]
    res["sim_csv_lap_s"] = statistics.median(
        [out.metadata["simulation_wall_time_s"]]
        + [simulate(lap).metadata["simulation_wall_time_s"] for _ in range(max(0, repeat - 1))])
    return res
