"""Per vehicle: the kinematic closed loop of the derived law on Section V's circle.

From Section V's start (1 m off a circle of R = 5 m, heading -0.7328 rad) with the
paper's gains, the kinematic model driven by u1 = v1*, u2 = the steering law and
the update law (10) (derive/vehicles/section_v.py, CVODES at rtol 1e-10; 1e-12
moves every figure below by < 1e-11):

* V stays under the envelope V(0) e^{-mu1 t} + mu2/mu1 (1 - e^{-mu1 t}) that Step n
  guarantees (the theorem's claim on this subsystem), up to the integrator's
  absolute tolerance;
* the state never leaves the domain, and the errors end in a small ball: |d| at the
  end below 1 cm (the leakage of (10) keeps bhat off b, so d settles a few mm off
  the path, -5.36 mm for the cars as in the paper's dynamic loop);
* the steady state is the one the geometry predicts for the reference point's
  circle of radius R - d (steering angle, articulation angle, wheel-speed ratio:
  docs/vehicles.md), to 1e-6; against radius R the difference is the
  first-order effect of d, below 1e-3.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from derive.vehicles import VEHICLES
from derive.vehicles.section_v import RADIUS, circle_figures


@pytest.fixture(scope="module")
def figures(vehicle_chain):
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = circle_figures(vehicle_chain(name))
        return cache[name]

    return get


@pytest.mark.parametrize("name", list(VEHICLES))
def test_V_stays_under_the_envelope_and_the_state_in_the_domain(figures, name):
    run, fig = figures(name)
    assert fig["V_excess_over_envelope"] < 1e-9  # CVODES atol is 1e-12 per state
    assert np.all(np.abs(run.q[:, 1]) < RADIUS)
    for i, state in enumerate(run.state_names[2:], start=2):
        assert np.all(np.abs(run.q[:, i]) < math.pi / 2), state
    assert abs(fig["d_final"]) < 0.01


@pytest.mark.parametrize("name", list(VEHICLES))
def test_steady_state_matches_the_geometry(figures, name):
    _, fig = figures(name)
    for key, value in fig["measured"].items():
        assert value == pytest.approx(fig["predicted_R_minus_d"][key], abs=1e-6), key
        assert abs(value - fig["predicted_R"][key]) < 1e-3, key


def test_no_kinematic_unknown_means_exact_convergence(figures):
    """The differential drive has no unknown in its kinematics: no Pi, no leakage, and
    V decays as e^{-2 k v1* t} to the integrator's noise."""
    run, fig = figures("diff_drive")
    assert fig["d_max_late"] < 1e-10 and run.V[-1] < 1e-20


def _committed():
    import json
    from pathlib import Path

    res = json.loads((Path(__file__).resolve().parents[1] / "results" / "vehicles.json")
                     .read_text())
    return {r["vehicle"]: r for r in res["rows"]}


def test_the_committed_results_hold_these_figures(figures):
    """results/vehicles.json (docs/vehicles.md renders from it) against the runs here."""
    for name, row in _committed().items():
        _, fig = figures(name)
        assert row["circle"]["d_final"] == pytest.approx(fig["d_final"], rel=1e-5, abs=1e-12)
        for key, value in row["circle"]["measured"].items():
            assert value == pytest.approx(fig["measured"][key], rel=1e-8), (name, key)


@pytest.fixture(scope="module")
def dynamic(vehicle_build):
    from derive.vehicles.section_v import circle_dynamic_figures

    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = circle_dynamic_figures(vehicle_build(name))
        return cache[name]

    return get


@pytest.mark.parametrize("name", list(VEHICLES))
def test_the_dynamic_loop_closes(dynamic, name):
    """The compiled Step-4 law on the derived plant (continuous time, CVODES): the state
    stays in the domain, the estimates in their bounds (to the integrator's resolution
    of the projection's sliding mode), d ends in the same mm-ball as the kinematic loop,
    u1 -> v1*, and the steady state is the geometry's for the circle of radius R - d."""
    fig = dynamic(name)
    assert fig["max_abs"]["d"] < RADIUS
    assert all(v < math.pi / 2 for k, v in fig["max_abs"].items() if k != "d")
    assert fig["est_bound_excursion"] < 1e-6
    assert abs(fig["d_final"]) < 0.01 and abs(fig["u1_minus_ref_final"]) < 1e-3
    for key, value in fig["measured"].items():
        assert value == pytest.approx(fig["predicted_R_minus_d"][key], abs=1e-6), key


def test_the_committed_results_hold_the_dynamic_figures(dynamic):
    for name, row in _committed().items():
        fig = dynamic(name)
        assert row["dynamic"]["d_final"] == pytest.approx(fig["d_final"], rel=1e-5), name
        for key, value in row["dynamic"]["measured"].items():
            assert value == pytest.approx(fig["measured"][key], rel=1e-8), (name, key)


def test_the_car_ends_where_the_runtime_reference_does(dynamic):
    """The pipeline's car on its derived plant against runtime.sim.engine's Section V
    (docs/corrected-law.md, the paper's law at rtol 1e-10): two independent routes to
    the same state (the kinematics, plant and law all re-derived here)."""
    import json
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "corrected-law.md").read_text()
    block = re.search(r"```json corrected_section_v\n(.*?)\n```", text, re.S)
    assert block, "docs/corrected-law.md has no corrected_section_v block"
    laws = json.loads(block.group(1))["laws"]
    ref = next(v for v in laws.values() if v["k_b"] == 0.0)["rtol=1e-10"]
    fig = dynamic("front_drive_car")
    assert 1e3 * fig["d_final"] == pytest.approx(ref["d_mm"], rel=1e-7)
    assert fig["measured"]["steer"] == pytest.approx(ref["beta"], rel=1e-8)
    assert fig["est_final"] == pytest.approx([ref["bhat"], ref["chat"]], rel=1e-8)
