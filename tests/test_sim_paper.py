"""Section V in closed loop on the reference integrator: what the paper claims, the torques,
and the agreement of the world and path frames.

The full 20 s of ``make sim`` (CVODES, rtol 1e-10, atol 1e-12, path frame: ~0.3 s).
The tolerance convergence of every quoted figure and the cross-checks against
IDAS and the compiled RK4 are in ``tests/test_engine.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime.sim.loop import frame_agreement, simulate
from runtime.sim.result import RunStatus
from runtime.sim.scenario import Frame, Scenario

T = 20.0


@pytest.fixture(scope="module")
def ref():
    return simulate(Scenario.paper(t_final=T))


@pytest.fixture(scope="module")
def world():
    # The world frame carries d as the difference of two O(R) positions: its absolute
    # error is rtol * R, so it needs rtol ~ atol to resolve d like the path frame.
    return simulate(Scenario.paper(t_final=T, frame=Frame.WORLD).replace(
        integration=dict(rtol=1e-12, atol=1e-12)))


def test_runs_to_the_end_inside_the_domain(ref):
    assert ref.status is RunStatus.COMPLETED, ref.reason
    integ = ref.metadata["integrator"]
    assert integ["name"] == "cvodes" and (integ["rtol"], integ["atol"]) == (1e-10, 1e-12)
    assert 0 < integ["steps"] < 20_000 and integ["failed_calls"] == 0
    assert ref.t[-1] == pytest.approx(T) and len(ref) == 20_001
    np.testing.assert_allclose(np.diff(ref.t), 1e-3, rtol=0, atol=1e-12)  # the output grid
    # The domain of Remark 1 / Theorem 2 on every sample (the guarded law's status).
    assert np.max(np.abs(ref["d"])) < 5.0
    assert np.max(np.abs(ref["theta"])) < math.pi / 2
    assert np.max(np.abs(ref["beta"])) < math.pi / 2
    assert np.all(1 - ref["curv"] * ref["d"] > 0)
    for name in ref.channels:
        assert np.isfinite(ref[name]).all(), name


def test_errors_enter_a_small_ball(ref):
    """Theorem 2: d, theta and v1 - v1* converge to a ball around 0.

    The ball does not shrink to 0: the leakage terms delta1 (bhat - b0),
    delta1 (chat - c0) hold the estimates off the true values (bhat -> 0.79 vs
    b = 0.77), so d settles at about -5.4 mm; and the law regulates
    u1 = v1 cos(theta) / (1 - curv d), the speed along the path, to v1*, so
    v1 - v1* -> v1* ((1 - curv d) / cos(theta) - 1) ~ +3.2 mm/s.  Tolerances: twice
    those values after the transient (t >= 4 s), and a decay of |d| by 99% from
    d(0) = 1 m; |d| < 1 cm from t = 1.06 s on.
    """
    late = ref.t >= 4.0
    d, theta, e = ref["d"][late], ref["theta"][late], ref.v1_error[late]
    assert np.max(np.abs(d)) < 0.01 and np.max(np.abs(d)) < 0.01 * abs(ref["d"][0])
    assert np.max(np.abs(theta)) < 1e-3
    assert np.max(np.abs(e)) < 0.01
    assert np.max(np.abs(ref["d"][ref.t >= 1.1])) < 0.01
    f = ref.final()
    curv = 1 / 5.0
    assert f["v1_error"] == pytest.approx(3.0 * ((1 - curv * f["d"]) / math.cos(f["theta"])
                                                 - 1), abs=1e-7)
    # Steady steering: psi_dot = v1 tan(beta) / l = curv u1 with the TRUE l = 1.3.
    assert f["beta"] == pytest.approx(math.atan(1.3 * curv / (1 - curv * f["d"])), abs=1e-4)
    assert abs(f["u_tilde1"]) < 1e-6 and abs(f["u_tilde2"]) < 1e-5
    # The figures docs/simulation.md quotes (converged in the tolerances: test_engine.py).
    assert f["d"] == pytest.approx(-5.3559434e-3, abs=1e-10)
    assert f["v1_error"] == pytest.approx(3.2135964e-3, abs=1e-10)
    assert f["chat"] == pytest.approx(1.9547667, abs=1e-7)


def test_estimates_stay_in_their_intervals_and_off_zero(ref):
    """(10), (14) in sliding form: bhat in [1/l_max, 1/l_min], chat in [1/r_max, 1/r_min],
    hence never through zero (Figs. 5, 6); both reach their lower bounds in the
    transient (the projection is active: chat at t = 8-26 ms, bhat at 0.40-0.63 s)."""
    (b_l, b_u), (c_l, c_u) = ref.metadata["estimate_bounds"]
    lo, hi = ref.extremum("bhat")
    assert b_l <= lo <= hi <= b_u and lo > 0
    assert lo == pytest.approx(b_l, abs=1e-12) and hi == pytest.approx(0.92598039, abs=1e-8)
    lo, hi = ref.extremum("chat")
    assert c_l <= lo <= hi <= c_u and lo > 0
    assert lo == pytest.approx(c_l, abs=1e-12) and hi == pytest.approx(2.0)
    on_c = ref.t[ref["chat"] <= c_l + 1e-12]
    assert 0.005 < on_c[0] < on_c[-1] < 0.03


def test_torques_are_bounded_and_not_large(ref):
    """Section V: "the control inputs ... are bounded and not large".  The converged
    peaks are in the first 10 ms (max |tau1| = 73.98 N m at 9.4 ms, max |tau2| = 47.29
    N m at 6.2 ms, located below the 1 ms grid); in the window 0.2-0.7 s, where the
    RK4 reference chattered at +-chi (~680 N m), they stay below 2.1 N m; after 2 s
    below 0.01 N m."""
    peaks = ref.metadata["peaks"]
    assert peaks["tau1"]["max"] == pytest.approx(73.98238, abs=1e-4)
    assert peaks["tau2"]["max"] == pytest.approx(47.29490, abs=1e-4)
    assert 0.009 < peaks["tau1"]["t_max"] < 0.0098 and 0.006 < peaks["tau2"]["t_max"] < 0.0065
    # The refined peak exceeds the grid's (the grid misses it by 0.35 %).
    assert peaks["tau1"]["max"] > peaks["tau1"]["grid_max"] > 0.99 * peaks["tau1"]["max"]
    assert ref.summary()["tau_max_abs"] == [peaks["tau1"]["max"], peaks["tau2"]["max"]]
    window = (ref.t > 0.2) & (ref.t < 0.7)
    assert np.max(np.abs(ref["tau1"][window])) < 1.2 and np.max(np.abs(ref["tau2"][window])) < 2.3
    late = ref.t >= 2.0
    assert np.max(np.abs(ref["tau1"][late])) < 0.01 and np.max(np.abs(ref["tau2"][late])) < 0.01
    # The mean torque over each output interval (a quadrature of the solver, outside
    # its error control) agrees with the trapezoid of the samples where the torque is
    # smooth on the grid's scale (measured within 1.4e-8 N m).
    trapezoid = (ref["tau1"][1:] + ref["tau1"][:-1]) / 2
    np.testing.assert_allclose(ref["tau1_avg"][1:][late[1:]], trapezoid[late[1:]], atol=1e-7)


def test_world_and_path_frames_agree(world, ref):
    """Same scenario, the pose projected on the path (closed form on the circle) vs
    model (1) integrated directly: the same ODE in two coordinate systems while
    |d| < R.  Measured over the 20 s: 2.8e-10 m in d, 4e-10 rad in theta, 5e-8 in the
    velocities (the transient), 2e-3 N m in tau2; finals within 1e-9 (s, x, y: the
    tolerance times the 60 m travelled)."""
    assert world.status is RunStatus.COMPLETED, world.reason
    a = frame_agreement(world, ref)
    for name in ("d", "theta", "bhat", "psi"):
        assert a[name] < 2e-9, (name, a[name])
    for name in ("beta", "v1", "v2", "chat"):
        assert a[name] < 5e-7, (name, a[name])
    assert a["tau1"] < 0.01 and a["tau2"] < 0.05
    for name in ("d", "theta", "beta", "v1", "v2", "bhat", "chat", "s", "x", "y", "psi"):
        assert a["final"][name] < 1e-8, (name, a["final"][name])


def test_stiffness_diagnostic(ref):
    """The implicit solver is not step-limited: the estimate carries the stiffness, and no
    field of a fixed step (those are an RK4 run's)."""
    s = ref.metadata["stiffness"]
    assert s["resolved"] and 10.0 < s["chi_max_late"] < 30.0 and s["rate_estimate"] > 1e3
    assert not {"step", "step_value", "step_limit", "rk4_dt_limit"} & set(s)
