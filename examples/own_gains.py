"""Set your own gains from Python and compare them with the paper's on Section V.

    python examples/own_gains.py
"""

import dataclasses
import os

import numpy as np

from runtime import ControllerParams
from runtime.sim import Scenario, simulate

T = float(os.environ.get("NHTRACK_EXAMPLE_T", 6.0))  # the tests run it short

# The reference integrator (CVODES, error-controlled) chooses its own steps.
paper = Scenario.paper(t_final=T)
# Any ControllerParams field; a bad value raises ValueError naming every bad field.
stiffer = dataclasses.replace(ControllerParams.paper(), k2=2.0, k3=2.0, k4=2.0,
                              Kp=(4.0, 0.0, 4.0))
for name, sc in (("paper gains", paper), ("k = 2, Kp = 4 I", paper.replace(controller=stiffer))):
    res = simulate(sc)
    late = res.t >= T / 2
    print(f"{name:16s} {res.status.value}: max |d| over t >= {T / 2:g} s = "
          f"{1000 * np.max(np.abs(res['d'][late])):.3f} mm, peak |tau2| = "
          f"{res.summary()['tau_max_abs'][1]:.4g} N m, "
          f"{res.metadata['integrator']['name']} steps = {res.metadata['integrator']['steps']}")
