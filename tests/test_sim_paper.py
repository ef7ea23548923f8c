"""Section V in closed loop: what the paper claims, frame agreement, step-size convergence.

Horizon 6 s instead of the paper's 20 s (``make sim`` runs 20 s): the transient
is over by ~3 s (Figs. 2-4); afterwards the state moves only through the leakage
of the estimates (time constant 1/delta1 = 10 s) on the sub-millimetre level, so
6 s shows the convergence claim at a third of the cost.  dt = 20 us is the
paper preset's step: RK4 resolves the robust term's boundary layer for
dt < ~48 us (``docs/simulation.md``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime.sim.loop import frame_agreement, simulate
from runtime.sim.result import RunStatus
from runtime.sim.scenario import Frame, Scenario

T = 6.0


@pytest.fixture(scope="module")
def world():
    return simulate(Scenario.paper(t_final=T))


@pytest.fixture(scope="module")
def path_frame():
    return simulate(Scenario.paper(t_final=T, frame=Frame.PATH))


@pytest.fixture(scope="module")
def world_coarse():
    return simulate(Scenario.paper(t_final=T, dt=4e-5))


def test_runs_to_the_end_inside_the_domain(world):
    assert world.status is RunStatus.COMPLETED, world.reason
    assert world.t[-1] == pytest.approx(T) and world.metadata["steps"] == round(T / 2e-5)
    # The domain of Remark 1 / Theorem 2, checked on every recorded sample (the
    # controller's guard checked every stage of every step: no DomainError).
    assert np.max(np.abs(world["d"])) < 5.0
    assert np.max(np.abs(world["theta"])) < math.pi / 2
    assert np.max(np.abs(world["beta"])) < math.pi / 2
    assert np.all(1 - world["curv"] * world["d"] > 0)
    for name in world.channels:
        assert np.isfinite(world[name]).all(), name


def test_errors_enter_a_small_ball(world):
    """Theorem 2: d, theta and v1 - v1* converge to a ball around 0.

    The ball does not shrink to 0: the leakage terms delta1 (bhat - b0),
    delta1 (chat - c0) hold the estimates off the true values (bhat -> 0.79 vs
    b = 0.77), so d settles at about -5 mm; and the law regulates
    u1 = v1 cos(theta) / (1 - curv d), the speed along the path, to v1*, so
    v1 - v1* -> v1* ((1 - curv d) / cos(theta) - 1) ~ +3 mm/s.  Tolerances: twice
    those values after the transient (t >= 4 s), and a decay of |d| by 99% from
    d(0) = 1 m.
    """
    late = world.t >= 4.0
    d, theta, e = world["d"][late], world["theta"][late], world.v1_error[late]
    assert np.max(np.abs(d)) < 0.01 and np.max(np.abs(d)) < 0.01 * abs(world["d"][0])
    assert np.max(np.abs(theta)) < 1e-3
    assert np.max(np.abs(e)) < 0.01
    f = world.final()
    curv = 1 / 5.0
    assert f["v1_error"] == pytest.approx(3.0 * ((1 - curv * f["d"]) / math.cos(f["theta"])
                                                 - 1), abs=1e-5)
    # Steady steering: psi_dot = v1 tan(beta) / l = curv u1 with the TRUE l = 1.3.
    assert f["beta"] == pytest.approx(math.atan(1.3 * curv / (1 - curv * f["d"])), abs=1e-4)
    assert abs(f["u_tilde1"]) < 1e-6 and abs(f["u_tilde2"]) < 1e-5


def test_estimates_stay_in_their_intervals_and_off_zero(world):
    """(10), (14): bhat in [1/l_max, 1/l_min], chat in [1/r_max, 1/r_min], over every
    step (the loop's extrema), hence never through zero (Figs. 5, 6)."""
    (b_l, b_u), (c_l, c_u) = world.metadata["estimate_bounds"]
    lo, hi = world.extremum("bhat")
    assert b_l <= lo <= hi <= b_u and lo > 0
    lo, hi = world.extremum("chat")
    assert c_l <= lo <= hi <= c_u and lo > 0
    # The lower bounds are reached in the transient: the projection is active.
    assert world.extremum("bhat")[0] == pytest.approx(b_l)
    assert world.extremum("chat")[0] == pytest.approx(c_l)


def test_world_and_path_frames_agree(world, path_frame):
    """Same scenario, pose projected on the path vs model (1) integrated directly.

    Away from the transient chatter they agree to RK4 accuracy: 1e-7 at t = 6 s
    (measured 4e-9 in d).  Over the whole run the positions agree to 1e-5 and the
    velocities to 1e-2: around t = 0.4 s the boundary layer of the robust term
    (chi ~ 680, width delta2 / chi ~ 1.5e-4) is far thinner than any affordable
    step resolves, the torques chatter at +-chi in both runs and the phase of that
    chatter depends on rounding (measured: 4e-7 m in d, 1.7e-3 m/s in v1).
    """
    assert path_frame.status is RunStatus.COMPLETED, path_frame.reason
    a = frame_agreement(world, path_frame)
    for name in ("s", "d", "theta", "beta", "v1", "v2", "bhat", "x", "y", "psi"):
        assert a["final"][name] < 1e-7, (name, a["final"][name])
    assert a["chat"] < 1e-4 and a["final"]["chat"] < 1e-4
    for name in ("s", "d", "theta", "x", "y", "psi", "bhat"):
        assert a[name] < 1e-5, (name, a[name])
    assert a["beta"] < 1e-4 and a["v1"] < 1e-2


def test_step_size_convergence(world, world_coarse):
    """Halving dt from 40 us to 20 us changes the final errors by less than 1e-5
    (measured <= 3e-6, from the unresolved chatter window; RK4's own error at these
    steps is ~1e-12).  chat moves by ~1e-3 because its drive u_tilde1 tau1 is where
    the chatter acts; afterwards chat only relaxes to c0 and does not feed back on
    the errors, hence the looser 5e-3."""
    fine, coarse = world.final(), world_coarse.final()
    for name in ("d", "theta", "beta", "v1_error"):
        assert abs(fine[name] - coarse[name]) < 1e-5, name
    assert abs(fine["bhat"] - coarse["bhat"]) < 1e-4
    assert abs(fine["chat"] - coarse["chat"]) < 5e-3


def test_stiffness_diagnostic_flags_coarse_steps(world):
    """At 20 us the boundary layer is resolved; the same estimate flags 1 ms."""
    s = world.metadata["stiffness"]
    assert s["resolved"] and 10.0 < s["chi_max_late"] < 30.0
    assert s["rk4_dt_limit"] > 2e-5
    assert 1e-3 > s["rk4_dt_limit"]  # the NOTES' 1 ms step is beyond it
