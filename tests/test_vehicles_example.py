"""docs/vehicles.md's worked example of a fifth vehicle runs through the pipeline.

The page's ``python fifth-vehicle`` block is executed as a module; the vehicle it
defines (the paper's car steering through a gear of unknown ratio) must derive:
its second channel gains an unknown gain with its own update law (14), and the
compiled law takes the three estimates and the new run-time parameters.
"""

from __future__ import annotations

import re
import types
from pathlib import Path

import numpy as np
import sympy as sp

DOC = Path(__file__).resolve().parents[1] / "docs" / "vehicles.md"


def _example_module():
    block = re.search(r"```python fifth-vehicle\n(.*?)\n```", DOC.read_text(), re.S)
    assert block, "docs/vehicles.md has no fifth-vehicle example"
    module = types.ModuleType("geared_steering_car")
    exec(compile(block.group(1), str(DOC), "exec"), module.__dict__)
    return module


def test_the_worked_example_derives():
    from derive.pipeline.assemble import build_vehicle_controller
    from derive.pipeline.numeric import controller_inputs, random_points

    mod = _example_module()
    veh = mod.geared_steering_car()
    build = build_vehicle_controller(veh)
    law, chain = build.law, build.chain
    beta = veh.q[3]
    assert chain.n == 3
    assert sp.simplify(law.B0 - sp.diag(1 / sp.cos(beta), 1)) == sp.zeros(2, 2)
    assert law.B1[1, 1] == mod.n and law.B1_hat[1, 1] == mod.nhat
    Is_min = veh.dynamics.inertia_lower_bounds[1]
    assert sp.simplify(law.J_lo[1] - Is_min * mod.nhat / mod.N_max) == 0
    assert [b for b in build.inputs if b[0] == "est"][0][1] == ("bhat", "chat", "nhat")
    assert {"gamma_n", "n0", "N_min", "N_max"} <= set(build.params)
    assert "nhat_cut" in build.diag_names and "nhat_below_n_u" in build.domain_names
    # The new update law is (14) for the steering channel: gamma_n u~2 tau2 - delta1 (nhat - n0).
    g = veh.input_gains[1]
    assert sp.simplify(law.xi[g] - law.u_tilde[1] * law.tau[1]) == 0
    for pt in random_points(chain, 3, 5):
        outs = build.controller(*controller_inputs(build, pt))
        assert all(np.all(np.isfinite(np.array(o))) for o in outs)
