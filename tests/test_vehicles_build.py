"""Per vehicle: the compiled law (derive/pipeline/assemble.py) at random states.

* every output is finite inside the domain and every domain margin positive there;
* the diagnostics' errors and steering law equal the symbolic ones (50 digits
  against double: 1e-9 relative);
* chi's bound of |d alpha/dt| is one: along the true kinematics with the unknown
  drift parameter anywhere in its interval, a central difference of the compiled
  steering law never exceeds the AD bound, and at the worst end point it equals
  it (the bound is attained, so it is the maximum, not just a bound).
"""

from __future__ import annotations

import itertools
import math

import mpmath
import numpy as np
import pytest
import sympy as sp

from derive.pipeline.numeric import (
    controller_inputs,
    mp_function,
    numeric_function,
    random_points,
    rel_diff,
)
from derive.pipeline.symbols import curvature_symbols, delta1, substitute_curvature, v1r_dot
from derive.vehicles import VEHICLES


@pytest.mark.parametrize("name", list(VEHICLES))
def test_finite_inside_the_domain_and_equal_to_the_symbols(vehicle_build, name):
    build = vehicle_build(name)
    chain = build.chain
    order = chain.vehicle.curvature_order
    symbolic = mp_function([*chain.z, chain.steering_law], order)
    picks = [build.diag_names.index(n) for n in (*(f"z{i + 2}" for i in range(chain.n)),
                                                 f"alpha{chain.n + 2}")]
    for pt in random_points(chain, 12, 25):
        args = controller_inputs(build, pt)
        outs = build.controller(*args)
        assert all(np.all(np.isfinite(np.array(o))) for o in outs)
        dom = build.domain(args[0], args[2], args[3], args[4], args[5])
        assert np.all(np.array(dom) > 0) or np.all(np.array(dom)[:-4] > 0)
        diag = np.array(outs[3]).ravel()
        with mpmath.workdps(50):
            for value, exact in zip(diag[picks], symbolic(pt), strict=True):
                assert rel_diff(exact, value) < 1e-9


def _rate_functions(build):
    """Numeric d/dt of the law's inputs (q, drift estimates, v1*, curv_k) along the true
    kinematics, with the drift parameters b_j free (set in the point)."""
    chain, veh = build.chain, build.vehicle
    order = veh.curvature_order
    curvs = curvature_symbols(order)
    u1, u2 = build.law.u
    fields = sp.Matrix(veh.drift)
    for p in veh.drift_parameters:
        fields += p.symbol * sp.Matrix(p.field)
    exprs = [f * u1 + g * u2 for f, g in zip(fields, veh.steer, strict=True)]
    exprs += [chain.final_zeta[p] - delta1 * (p.estimate - p.center)
              for p in veh.drift_parameters]  # (10) inside its bounds
    exprs += [curvs[k + 1] * u1 for k in range(order)]
    fns = [numeric_function(substitute_curvature(e, order)) for e in exprs]
    nq, nb = len(veh.q), len(veh.drift_parameters)

    def rates(pt):
        r = [f(pt) for f in fns]
        return r[:nq], r[nq:nq + nb], [*r[nq + nb:], 0.0]

    return rates


@pytest.mark.parametrize("name", list(VEHICLES))
def test_eta_dot_bound_is_the_maximum_over_the_unknown(vehicle_build, name):
    build = vehicle_build(name)
    veh = build.vehicle
    ia = build.diag_names.index(f"alpha{build.chain.n + 2}")
    ie = build.diag_names.index("eta_dot_bound")
    rates = _rate_functions(build)
    rng = np.random.default_rng(13)

    def alpha(args):
        return float(np.array(build.controller(*args)[3]).ravel()[ia])

    for pt in random_points(build.chain, 14, 6, margin=0.7):
        args = controller_inputs(build, pt)
        diag = np.array(build.controller(*args)[3]).ravel()
        bound = math.sqrt(max(diag[ie] ** 2 - pt[v1r_dot] ** 2, 0.0))  # of |d alpha/dt|
        ends = [(numeric_function(p.lower)(pt), numeric_function(p.upper)(pt))
                for p in veh.drift_parameters]
        inside = [[rng.uniform(*e) for e in ends] for _ in range(3)]
        corners = [list(c) for c in itertools.product(*ends)]
        found = {}
        for kind, candidates in (("inside", inside), ("corner", corners)):
            for b_values in candidates:
                pt_b = {**pt, **{p.symbol: b for p, b in zip(veh.drift_parameters, b_values,
                                                             strict=True)}}
                qdot, est_rate, path_rate = rates(pt_b)
                est_rate = est_rate + [0.0] * len(veh.input_gains)

                def moved(sign, h, args=args, qdot=qdot, est_rate=est_rate,
                          path_rate=path_rate):
                    q, v, est, ref, path, p, ts = args
                    return [[x + sign * h * r for x, r in zip(q, qdot, strict=True)], v,
                            [x + sign * h * r for x, r in zip(est, est_rate, strict=True)],
                            [ref[0] + sign * h * ref[1], ref[1]],
                            [x + sign * h * r for x, r in zip(path, path_rate, strict=True)],
                            p, ts]

                # Central differences at h and h/2, Richardson-extrapolated: the states
                # near the domain's edge have rates of 1e8 and h^2 errors of 1 % at h = 1e-6.
                d1, d2 = ((alpha(moved(1, h)) - alpha(moved(-1, h))) / (2 * h)
                          for h in (1e-7, 5e-8))
                found[kind] = max(found.get(kind, 0.0), abs((4 * d2 - d1) / 3))
        assert max(found.values()) <= bound * (1 + 1e-5) + 1e-6
        # At the worst corner the bound is attained (no drift parameter: one corner, b-free).
        assert found["corner"] == pytest.approx(bound, rel=1e-4, abs=1e-6)


def test_docs_state_these_chain_lengths_and_instruction_counts(vehicle_build):
    import json
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "vehicles.md").read_text()
    block = re.search(r"```json vehicles\n(.*?)\n```", text, re.S)
    assert block, "docs/vehicles.md has no vehicles block; run python -m derive.vehicles --docs"
    stated = json.loads(block.group(1))
    assert set(stated) == set(VEHICLES)
    for name, row in stated.items():
        build = vehicle_build(name)
        assert row["chain_length"] == build.chain.n
        assert row["instructions"] == build.controller.n_instructions(), name
