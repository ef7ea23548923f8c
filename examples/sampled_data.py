"""A sampled-data (digital) controller: the law every Ts with the torques held, on Section V.

    python examples/sampled_data.py

The default law widens its robust term's boundary layer with Ts (kappa_ts = 2), the
paper's law (variant "paper") does not: at 1 kHz the second chatters.
"""

import os

import numpy as np

from runtime.sim import Mode, Scenario, simulate

T = float(os.environ.get("NHTRACK_EXAMPLE_T", 5.0))

base = Scenario.paper(t_final=T).replace(
    integration=dict(mode=Mode.SAMPLED, Ts=1e-3, dt=1e-4, record_interval=None))
for variant in ("sampled", "paper"):
    sc = base.replace(controller=base.controller.with_variant(variant))
    res = simulate(sc)
    late = res.t >= T / 2
    flips = int(np.sum(np.diff(np.sign(res["tau2"][late])) != 0))
    print(f"law {variant!r:9s} at Ts = 1 ms: {res.status.value}, max |d| late = "
          f"{1000 * np.max(np.abs(res['d'][late])):.2f} mm, tau2 sign changes late = {flips}, "
          f"resolved = {res.resolved}")
