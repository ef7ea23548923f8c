"""A small Monte Carlo: 16 robots drawn over the paper's bounds, on your own CSV track.

    python examples/monte_carlo.py

Runs the compiled rollout on the local cores (``run_batch(..., client=...)`` takes a
Dask cluster with ``pip install 'nhtrack[dask]'``).
"""

import dataclasses
import os
from pathlib import Path

from runtime import ControllerParams
from runtime.sim import paths
from runtime.sim.plant import RobotParams
from runtime.sim.rollout import RolloutCase, Scheme
from runtime.studies.montecarlo import Sampling, run_batch, sample_cases

HERE = Path(__file__).resolve().parent
T = float(os.environ.get("NHTRACK_EXAMPLE_T", 10.0))
N = int(os.environ.get("NHTRACK_EXAMPLE_RUNS", 16))

track = paths.SplinePath.from_csv(HERE / "data" / "track.csv", closed=True)
base = RolloutCase(controller=dataclasses.replace(ControllerParams.paper(), R=track.R),
                   robot=RobotParams.paper(), path=track, q0=(0.0, 0.5, 0.1, 0.0),
                   v0=(0.0, 0.0), est0=(0.91, 2.0), v1_ref=3.0, dt=4e-5,
                   t_final=round(T / 4e-5) * 4e-5, scheme=Scheme.CONTINUOUS)
cases = sample_cases(N, seed=1, base=base, sampling=Sampling(d0=(-0.3, 0.3)))
batch = run_batch(cases, progress=False)
agg = batch.aggregate()
print(f"{N} runs of {T:g} s on the {track.length:.0f} m track in {batch.wall_s:.2f} s "
      f"({batch.executor})")
for key in sorted(agg):
    print(f"  {key}: {agg[key]}")
