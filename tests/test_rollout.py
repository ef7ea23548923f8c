"""Compiled rollout: same trajectories as a Python RK4 loop, domain exits with reasons."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from runtime import Backend, Controller, ControllerParams
from runtime.control import artifacts
from runtime.sim.plant import Plant, RobotParams
from runtime.sim.rollout import (
    STATE,
    CompiledRollout,
    CurvatureFamily,
    RolloutCase,
    Scheme,
)

# The C of the rollout and of the controller/plant kernels are compiled with the
# same flags (no fused multiply-add), so the loops agree to rounding; 1e-9 is
# the bound, with room for a few ulps amplified over the run.
RTOL = 1e-9


@pytest.fixture(scope="module")
def runner():
    return CompiledRollout(backend=Backend.COMPILED)


def _curvature(path: CurvatureFamily, s: float) -> tuple[float, float, float, float]:
    w = 2 * math.pi / path.wavelength
    sn, cs = math.sin(w * s), math.cos(w * s)
    a = path.a
    return (path.k0 + a * sn, a * w * cs, -a * w**2 * sn, -a * w**3 * cs)


def python_rk4(case: RolloutCase) -> np.ndarray:
    """The closed loop of ``case`` in plain Python around the compiled kernels."""
    k = Controller(case.controller).kernel()
    plant = Plant(case.robot).kernel("plant_path")
    lo, hi = case.controller.estimate_box
    k.ref[:] = (case.v1_ref, 0.0)
    dt, h2, h6 = case.dt, case.dt / 2, case.dt / 6

    def controller(x: np.ndarray, Ts: float) -> None:
        k.q[:], k.v[:] = x[0:4], x[4:6]
        k.est[:] = np.clip(x[6:10], lo, hi)
        k.path[:] = _curvature(case.path, x[0])
        k.Ts[0] = Ts
        if k() != 0:
            k.check()

    def plant_rhs(x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        plant["q"][:], plant["v"][:], plant["tau"][:] = x[0:4], x[4:6], tau
        plant["curv"][0] = _curvature(case.path, x[0])[0]
        plant.run()
        return np.concatenate([plant["qdot"], plant["vdot"]])

    def f(x: np.ndarray) -> np.ndarray:
        controller(x, 0.0)
        return np.concatenate([plant_rhs(x, k.tau), k.est_dot])

    xs = [case.x0]
    x = case.x0
    for _ in range(case.n_steps):
        if case.scheme is Scheme.CONTINUOUS:
            a = f(x)
            b = f(x + h2 * a)
            c = f(x + h2 * b)
            d = f(x + dt * c)
            x = x + h6 * (a + 2 * (b + c) + d)
            x[6:10] = np.clip(x[6:10], lo, hi)
        else:
            controller(x, dt)
            tau, y = k.tau.copy(), x[:6]
            a = plant_rhs(y, tau)
            b = plant_rhs(y + h2 * a, tau)
            c = plant_rhs(y + h2 * b, tau)
            d = plant_rhs(y + dt * c, tau)
            x = np.concatenate([y + h6 * (a + 2 * (b + c) + d), k.est_next])
        xs.append(x)
    return np.array(xs)


def relative_error(got: np.ndarray, ref: np.ndarray) -> float:
    """Max over time of |got - ref|, per column relative to the column's magnitude."""
    scale = np.maximum(np.abs(ref).max(axis=0), 1e-300)
    return float((np.abs(got - ref).max(axis=0) / scale).max())


CASES = {
    "paper_zoh_1ms": RolloutCase.paper(scheme=Scheme.ZOH, dt=1e-3, t_final=2.0),
    "paper_continuous_0.1ms": RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=1e-4,
                                                t_final=0.3),
    "sinusoid_other_robot_zoh": dataclasses.replace(
        RolloutCase.paper(scheme=Scheme.ZOH, dt=1e-3, t_final=1.5,
                          robot=RobotParams(m=1.7, I=0.6, l=0.9, r=0.55)),
        path=CurvatureFamily(k0=0.0, a=0.15, wavelength=12.0), q0=(0.3, -0.5, 0.3, 0.1)),
    # The offset estimates in the state (continuous) and in est_next (ZOH).
    "offset_free_zoh": dataclasses.replace(
        RolloutCase.paper(scheme=Scheme.ZOH, dt=1e-3, t_final=1.5),
        controller=ControllerParams.paper().with_variant("offset_free")),
    "offset_free_continuous": dataclasses.replace(
        RolloutCase.paper(scheme=Scheme.CONTINUOUS, dt=1e-4, t_final=0.2),
        controller=ControllerParams.paper().with_variant("offset_free")),
}


@pytest.mark.parametrize("name", CASES)
def test_rollout_equals_python_rk4(runner, name):
    case = CASES[name]
    res = runner.run(case)
    assert res.completed, res.exit
    ref = python_rk4(case)
    assert res.state.shape == ref.shape == (case.n_steps + 1, len(STATE))
    assert relative_error(res.state, ref) <= RTOL


def test_rollout_equals_serialized_step(runner):
    """The C loop against the same loop in Python over the serialized CasADi step."""
    case = RolloutCase.paper(dt=1e-3, t_final=0.5)
    got = runner.run(case, diag=True)
    ref = CompiledRollout(backend=Backend.CASADI).run(case, diag=True)
    assert relative_error(got.state, ref.state) <= RTOL
    assert relative_error(got.tau, ref.tau) <= RTOL
    assert relative_error(got.diag, ref.diag) <= RTOL
    np.testing.assert_allclose(got.margins, ref.margins, rtol=RTOL, atol=1e-12)


def test_simulate_path_frame_matches(runner):
    """The Python closed loop of runtime.sim.loop (path frame) on the same case."""
    simulate = pytest.importorskip("runtime.sim.loop")
    from runtime.sim.scenario import Frame, Mode, Scenario

    for mode, scheme, dt, t_final in ((Mode.SAMPLED, Scheme.ZOH, 1e-3, 1.0),
                                      (Mode.CONTINUOUS, Scheme.CONTINUOUS, 1e-4, 0.2)):
        sc = Scenario.paper(t_final=t_final, dt=dt, frame=Frame.PATH)
        sc = sc.replace(integration=dict(mode=mode, Ts=dt if mode is Mode.SAMPLED else None,
                                         record_interval=dt, solver="rk4"))
        sim = simulate.simulate(sc)
        assert sim.ok, sim.reason
        res = runner.run(RolloutCase.from_scenario(sc))
        assert scheme is res.case.scheme
        got = res.state
        ref = np.column_stack([sim[name] for name in STATE])
        assert got.shape == ref.shape
        assert relative_error(got, ref) <= RTOL, mode


def test_paper_zoh_one_khz_runs_20s(runner):
    res = runner.run(RolloutCase.paper())
    assert res.completed
    assert len(res.t) == 20_001 and res.t[-1] == pytest.approx(20.0)
    assert np.isfinite(res.state).all() and np.isfinite(res.tau).all()
    # Sampled data at 1 kHz settles near the path (|d| of a few mm, v1 near 3 m/s).
    assert abs(res["d"][-1]) < 0.02 and abs(res["v1"][-1] - 3.0) < 0.05


@pytest.mark.parametrize("scheme, dt", [(Scheme.ZOH, 1e-3), (Scheme.CONTINUOUS, 1e-4)])
def test_exit_mid_run_by_margin_name(runner, scheme, dt):
    """Weak gains, heading out of the tube: the run stops at the first state outside
    the domain, names the failed margin and returns no NaN; the Python loop over
    the serialized step stops at the same state for the same reason.  The paper's
    law (kappa_ts = 0): the sampled-data law keeps this ZOH run inside the domain."""
    ctrl = dataclasses.replace(ControllerParams.paper().with_variant("paper"),
                               k2=0.01, k3=0.01, k4=0.01)
    case = dataclasses.replace(RolloutCase.paper(t_final=2.0, scheme=scheme, dt=dt),
                               controller=ctrl, q0=(0.0, -3.0, -0.5, 0.0), v0=(3.0, 0.0))
    res = runner.run(case)
    ex = res.exit
    assert ex is not None and ex.step > 10 and ex.time == pytest.approx(ex.step * dt)
    names = [m.name for m in artifacts.layout().margins]
    assert ex.reason in names and ex.margin <= 0
    assert res.margins[-1, names.index(ex.reason)] == ex.margin
    assert (res.margins[:-1, :4] > 0).all()  # every earlier state was inside
    assert str(ex).startswith(f"left the domain at t = {ex.time:.6g} s")
    assert np.isfinite(res.state).all() and np.isfinite(res.tau).all()
    assert len(res.state) == ex.step + 1 and len(res.tau) == ex.step
    ref = CompiledRollout(backend=Backend.CASADI).run(case)
    assert ref.exit.reason == ex.reason and ref.exit.step == ex.step


@pytest.mark.parametrize("change, reason", [
    (dict(q0=(0.0, 1.0, -0.7328, 1.6)), "beta_within_half_pi"),
    (dict(q0=(0.0, 5.5, 0.0, 0.0)), "d_within_R"),
    (dict(est0=(0.5, 2.0)), "bhat_above_b_l"),
    (dict(v1_ref=0.05), "v1_ref_at_least_eps_v"),
])
def test_initial_state_outside_domain(runner, change, reason):
    case = dataclasses.replace(RolloutCase.paper(t_final=0.1), **change)
    for backend in (Backend.COMPILED, Backend.CASADI):
        res = CompiledRollout(backend=backend).run(case)
        assert res.exit is not None and res.exit.reason == reason
        assert res.exit.step == 0 and res.exit.time == 0.0 and res.exit.margin <= 0
        assert len(res.state) == 1 and len(res.tau) == 0


def test_case_validation():
    base = RolloutCase.paper()
    with pytest.raises(ValueError, match="t_final"):
        dataclasses.replace(base, t_final=1.0005)
    with pytest.raises(ValueError, match="q0"):
        dataclasses.replace(base, q0=(0.0, 1.0))
    with pytest.raises(ValueError, match="dt"):
        dataclasses.replace(base, dt=-1e-3)
    with pytest.raises(ValueError, match="slope"):
        dataclasses.replace(base, robot=RobotParams(m=1, I=1, l=1.3, r=0.4, slope=0.1))
    with pytest.raises(ValueError, match="robot"):
        dataclasses.replace(base, robot=base.controller)


def test_state_names_match_the_derivation():
    from derive.rollout import STATE as DERIVED

    assert STATE == DERIVED


def test_result_lookup(runner):
    res = runner.run(RolloutCase.paper(t_final=0.01), diag=True)
    assert res["d"][0] == 1.0 and res["tau1"].shape == (10,)
    assert res["chi"].shape == (10,) and res["d_within_R"].shape == (11,)
    with pytest.raises(KeyError, match="diag=True"):
        runner.run(RolloutCase.paper(t_final=0.01))["chi"]
    with pytest.raises(KeyError):
        res["nope"]


def test_module_level_rollout_returns(runner):
    # rollout() builds its shared CompiledRollout under a lock; it used to hold the
    # driver's own (non-reentrant) lock, which load_driver takes again: a deadlock.
    from runtime.sim.rollout import rollout

    case = RolloutCase.paper(dt=1e-3, t_final=0.01)
    res = rollout(case)
    assert res.completed and len(res.t) == 11
    np.testing.assert_array_equal(res.state, runner.run(case).state)
