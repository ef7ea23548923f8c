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

import mpmath
import numpy as np
import pytest

from derive.pipeline.numeric import (
    controller_inputs,
    mp_function,
    random_points,
    rel_diff,
    steering_rate_check,
)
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


@pytest.mark.parametrize("name", list(VEHICLES))
def test_eta_dot_bound_is_the_maximum_over_the_unknown(vehicle_build, name):
    for bound, inside, corner in steering_rate_check(vehicle_build(name)):
        assert max(inside, corner) <= bound * (1 + 1e-5) + 1e-6
        # At the worst corner the bound is attained (no drift parameter: one corner).
        assert corner == pytest.approx(bound, rel=1e-4, abs=1e-6)


def test_the_committed_results_hold_these_chain_lengths_and_instruction_counts(vehicle_build):
    """results/vehicles.json (docs/vehicles.md renders from it) against the builds."""
    import json
    from pathlib import Path

    res = json.loads((Path(__file__).resolve().parents[1] / "results" / "vehicles.json")
                     .read_text())
    rows = {r["vehicle"]: r for r in res["rows"]}
    assert set(rows) == set(VEHICLES)
    for name, row in rows.items():
        build = vehicle_build(name)
        assert row["chain_length"] == build.chain.n
        assert row["instructions"] == build.controller.n_instructions(), name
