"""The reference integrator (runtime.sim.engine): convergence in the tolerances, cross-checks
against IDAS and the compiled RK4, domain exits, solver failures, the scenario's inputs.

Section V runs in ~0.1-0.3 s on CVODES; the RK4 cross-checks use the compiled rollout.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from runtime.sim import engine
from runtime.sim.engine.convergence import figures
from runtime.sim.loop import frame_agreement, simulate
from runtime.sim.result import RunStatus
from runtime.sim.rollout import CompiledRollout, RolloutCase, Scheme
from runtime.sim.scenario import (
    Frame,
    Friction,
    InitialState,
    Scenario,
    SpeedProfile,
    TorqueDisturbance,
    load_scenario,
)

ROOT = Path(__file__).resolve().parents[1]
STATE = ("s", "d", "theta", "beta", "v1", "v2", "bhat", "chat")


def paper(rtol: float = 1e-10, atol: float = 1e-12, **integ) -> Scenario:
    return Scenario.paper().replace(integration=dict(rtol=rtol, atol=atol, **integ))


@pytest.fixture(scope="module")
def by_tolerance():
    """Section V, 20 s, at three tolerances a hundredfold apart."""
    return {tol: simulate(paper(*tol)) for tol in ((1e-8, 1e-10), (1e-10, 1e-12),
                                                   (1e-12, 1e-14))}


def test_figures_converge_with_the_tolerances(by_tolerance):
    """Every quoted figure, torque peaks included, stops moving as the tolerances
    tighten: from (1e-8, 1e-10) to the default (1e-10, 1e-12) and from there to
    (1e-12, 1e-14) (measured: d 2.5e-11 then 2e-12 m, chat 8e-8 then 5e-10, peaks
    4e-6 then 1.3e-7 N m).  Bounds: what docs/simulation.md quotes, with margin."""
    coarse, default, fine = (figures(r) for r in by_tolerance.values())
    for r in by_tolerance.values():
        assert r.status is RunStatus.COMPLETED, r.reason
    bounds = {"d": 1e-6, "theta": 1e-10, "v1_error": 1e-6, "chat": 1e-6, "bhat_min": 1e-9,
              "bhat_max": 1e-7, "tau1_peak": 1e-4, "tau2_peak": 1e-4}  # mm, rad, mm/s, N m
    for name, bound in bounds.items():
        assert abs(coarse[name] - default[name]) < bound, name
        assert abs(default[name] - fine[name]) < bound / 10, name
    # The work grows with the tolerance: ~4000 steps at the default.
    steps = [r.metadata["integrator"]["steps"] for r in by_tolerance.values()]
    assert steps[0] < steps[1] < steps[2] < 20_000


def test_cvodes_idas_agree(by_tolerance):
    """IDAS (a different method and error control on the same right-hand side) at the
    default tolerances: every state within 1e-6 over the run (the transient;
    measured 4e-8 in v2), within 1e-9 at 20 s, chat within 2e-9 (the slowest figure:
    at the default tolerances chat(20 s) is 9e-10 from its value at (1e-12, 1e-14) on
    the compiled engine, 5e-10 in the SX virtual machine, 3e-10 with IDAS)."""
    cv = by_tolerance[(1e-10, 1e-12)]
    ida = simulate(paper(solver="idas"))
    assert ida.status is RunStatus.COMPLETED and ida.metadata["integrator"]["name"] == "idas"
    for name in STATE:
        assert np.max(np.abs(cv[name] - ida[name])) < 1e-6, name
        assert abs(cv[name][-1] - ida[name][-1]) < (2e-9 if name == "chat" else 1e-9), name


def test_compiled_rk4_converges_to_the_reference(by_tolerance):
    """The compiled fixed-step RK4 (continuous scheme, path frame).  It is first order
    where the projection clamps (chat on its bound at 8-26 ms), so over the first
    0.2 s its distance to CVODES shrinks as dt halves (measured d: 3.6e-5, 2.3e-5,
    6.5e-6 at 40, 20, 10 us); at 20 s the states agree to 1e-8 (measured 2e-10 m in d
    at 40 us) except chat (first order: 5e-4) and s (the phase, 4e-4 m)."""
    cv = simulate(Scenario.paper(t_final=0.2))
    runner = CompiledRollout()
    errs = []
    for dt in (4e-5, 2e-5, 1e-5):
        res = runner.run(RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=dt, t_final=0.2))
        x = res.state[::round(1e-3 / dt)]
        errs.append(np.max(np.abs(cv["d"] - x[:, 1])))
    assert errs[2] < errs[1] < errs[0] < 1e-4
    ref = by_tolerance[(1e-10, 1e-12)]
    rk4 = runner.run(RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=4e-5)).state[-1]
    for j, name in enumerate(STATE):
        bound = {"s": 1e-3, "chat": 2e-3}.get(name, 1e-8)
        assert abs(ref[name][-1] - rk4[j]) < bound, name


def test_world_frame_engine_matches_the_python_rk4_loop():
    """The world-frame closed loop (closed-form projection in the CasADi right-hand
    side) against the Python RK4 loop (projection by Newton), 0.2 s at 10 us: RK4's
    own error there (first order at the clamp of chat; measured 6.5e-6 m in d,
    2.4e-5 rad in beta) is the same as in the path frame, to 1 %."""
    runs = {}
    for frame in (Frame.WORLD, Frame.PATH):
        sc = Scenario.paper(t_final=0.2, dt=1e-5, frame=frame)
        cv = simulate(sc.replace(integration=dict(rtol=1e-12, atol=1e-12)))
        rk = simulate(sc.replace(integration=dict(solver="rk4")))
        assert cv.metadata["integrator"]["name"] == "cvodes"
        runs[frame] = frame_agreement(cv, rk)
    for name in ("x", "y", "psi", "s", "d", "theta", "beta", "v1", "bhat", "chat"):
        world, path = runs[Frame.WORLD][name], runs[Frame.PATH][name]
        assert world < 2e-3 and abs(world - path) < 0.01 * path + 1e-9, (name, world, path)


def test_far_from_the_path_reports_a_solver_failure_not_a_result():
    """Starting 4 m off the circle (R = 5) at theta = 0.9: chi reaches ~1e9 within
    15 ms and CVODES gives up (Newton failures at h ~ 1e-12 s).  The run says so:
    status, SUNDIALS' flag and message, the time; every recorded sample finite and
    before it."""
    sc = Scenario.paper(t_final=2.0).replace(
        initial=InitialState(q=(0.0, 4.0, 0.9, 0.5), v=(0.0, 0.0)))
    res = simulate(sc)
    assert res.status is RunStatus.SOLVER_FAILURE and not res.ok
    assert "CV_" in res.reason and "failed after t =" in res.reason and "chi" in res.reason
    assert res.t[-1] < 0.1 and len(res) > 1
    for name in res.channels:
        assert np.isfinite(res[name]).all(), name
    assert res.metadata["integrator"]["failed_calls"] >= 1


def test_domain_exit_is_located_and_named():
    """A straight line with a 2 m tube (h = identity, smooth at |d| = R), starting 1 cm
    inside it and heading out: OutsideTubeError, located to a bracket of < 40 ns; the last
    sample is the last state inside."""
    sc = load_scenario(ROOT / "scenarios" / "straight_line.toml").replace(
        controller=dict(R=2.0), initial=InitialState(q=(0.0, 1.99, 0.2, 0.0), v=(1.0, 0.0)),
        integration=dict(t_final=2.0))
    res = simulate(sc)
    assert res.status is RunStatus.DOMAIN_ERROR
    assert res.reason.startswith("OutsideTubeError") and "d_within_R" in res.reason
    assert 2.0 - 1e-7 < res["d"][-1] < 2.0 and res.t[-1] < 0.05
    bracket = float(res.reason.split("left the domain within ")[1].split(" s")[0])
    assert bracket < 4e-8


def test_output_grid_is_the_users():
    sc = Scenario.paper(t_final=0.2505).replace(integration=dict(record_interval=2e-3))
    res = simulate(sc)
    assert res.ok, res.reason
    np.testing.assert_allclose(res.t[:-1], 2e-3 * np.arange(len(res) - 1), atol=1e-12)
    assert res.t[-1] == pytest.approx(0.2505)


def test_forces_and_speed_profile_enter_the_right_hand_side():
    """Friction, a sinusoidal disturbance and a ramp of v1* in closed form: the recorded
    values are the scenario's own functions at the samples; the loop still tracks."""
    fr = Friction(coulomb=(0.2, 0.05), viscous=(0.1, 0.02), limit=(2.0, 1.0))
    dist = TorqueDisturbance(amplitude=(0.3, 0.05), frequency=(0.5, 2.0))
    speed = SpeedProfile(kind="ramp", v=3.0, v_end=2.0, t_start=1.0, duration=2.0)
    sc = Scenario.paper(t_final=5.0).replace(friction=fr, disturbance=dist, speed=speed)
    res = simulate(sc)
    assert res.status is RunStatus.COMPLETED and res.metadata["integrator"]["name"] == "cvodes"
    expect = np.array([np.add(dist(t), fr(v1, v2)) for t, v1, v2 in
                       zip(res.t, res["v1"], res["v2"], strict=True)])
    np.testing.assert_allclose(res["tau_dist1"], expect[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res["tau_dist2"], expect[:, 1], rtol=1e-12, atol=1e-12)
    ref = np.array([speed(t) for t in res.t])
    np.testing.assert_allclose(res["v1_ref"], ref[:, 0], atol=1e-12)
    np.testing.assert_allclose(res["v1_ref_dot"], ref[:, 1], atol=1e-12)
    assert np.max(np.abs(res["d"][res.t >= 4.0])) < 0.02


def test_where_the_engine_does_not_apply():
    """The waypoint path (no closed-form curvature) runs in the RK4 loop by default, the
    reason recorded; asking for cvodes there is an error naming it."""
    sc = load_scenario(ROOT / "scenarios" / "waypoints.toml").replace(
        integration=dict(t_final=0.01, dt=1e-4))
    assert engine.unsupported(sc) is not None
    res = simulate(sc)
    assert res.metadata["integrator"]["name"] == "rk4"
    assert "WaypointPath" in res.metadata["integrator"]["why"]
    with pytest.raises(ValueError, match="integration.solver = 'cvodes'"):
        simulate(sc.replace(integration=dict(solver="cvodes")))
    with pytest.raises(ValueError, match="sampled mode"):
        Scenario.paper().replace(integration=dict(mode="sampled", Ts=1e-3, dt=1e-3,
                                                  solver="cvodes"))


def test_closed_loop_is_the_generated_law_and_plant():
    """The composed right-hand side at a state equals the compiled controller + plant."""
    from runtime import Controller
    from runtime.sim.plant import Plant

    sc = Scenario.paper()
    loop = engine.closed_loop(sc)
    # The paper's scenario has no offset estimates (w_max = 0: their box is the point 0),
    # so they are not integrated: the state is (q, v, bhat, chat) and the law gets what = 0.
    assert loop.state == ("s", "d", "theta", "beta", "v1", "v2", "bhat", "chat")
    x = np.array([0.3, 0.4, -0.2, 0.1, 1.5, 0.2, 0.85, 2.2])
    xdot, tau = (np.asarray(a).ravel() for a in loop.rhs(0.0, x))
    out = Controller(sc.controller).evaluate(q=x[:4], v=x[4:6], est=(*x[6:], 0.0, 0.0),
                                             ref=(3.0, 0.0), path=(0.2, 0.0, 0.0, 0.0))
    np.testing.assert_allclose(tau, out.tau, rtol=1e-13)
    qdot, vdot = Plant(sc.robot).path(x[:4], x[4:6], out.tau, 0.2)
    np.testing.assert_allclose(xdot, np.r_[qdot, vdot, out.est_dot[:2]], rtol=1e-12,
                               atol=1e-14)
    # The offset-free law integrates its offset estimates too.
    free = engine.closed_loop(sc.replace(controller=sc.controller.with_variant("offset_free")))
    assert free.state[-2:] == ("what1", "what2") and len(free.state) == 10
    x10 = np.r_[x, 0.3, -0.1]
    xdot, tau = (np.asarray(a).ravel() for a in free.rhs(0.0, x10))
    out = Controller(free_params := sc.controller.with_variant("offset_free")).evaluate(
        q=x[:4], v=x[4:6], est=x10[6:], ref=(3.0, 0.0), path=(0.2, 0.0, 0.0, 0.0))
    assert free_params.w_max[0] > 0.3
    np.testing.assert_allclose(tau, out.tau, rtol=1e-13)
    np.testing.assert_allclose(xdot[6:], out.est_dot, rtol=1e-12, atol=1e-14)
    assert math.isclose(loop.measure(0.0, x)[4][0], 0.2)


def test_solver_settings_are_validated():
    from runtime.sim.scenario import Integration

    with pytest.raises(ValueError, match="integration.solver"):
        Integration(t_final=1.0, solver="euler")
    with pytest.raises(ValueError, match="integration.rtol"):
        Integration(t_final=1.0, rtol=0.0)
    with pytest.raises(ValueError, match="integration.atol"):
        Integration(t_final=1.0, atol=-1.0)
    integ = Integration(t_final=1.0, solver="idas", rtol=1e-9, atol=1e-11)
    assert integ.to_dict()["solver"] == "idas" and integ.to_dict()["rtol"] == 1e-9
