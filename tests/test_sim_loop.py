"""The fixed-step RK4 loop's mechanics: stopping at the domain boundary, sampled-data mode,
non-parametric uncertainty, time-varying speed, prebuilt objects."""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime import Controller, ControllerParams, LawVariant
from runtime.sim.loop import frame_agreement, simulate
from runtime.sim.plant import Plant, RobotParams
from runtime.sim.result import RunStatus
from runtime.sim.scenario import (
    Frame,
    Friction,
    InitialState,
    Mode,
    Scenario,
    SpeedProfile,
    TorqueDisturbance,
)


def _rk4_paper(*, frame: Frame = Frame.WORLD, **kw) -> Scenario:
    """The paper's scenario in the fixed-step RK4 loop (the loop this module tests; the
    reference integrator has its own tests in test_engine.py)."""
    return Scenario.paper(frame=frame, **kw).replace(integration=dict(solver="rk4"))


def weak_gains_heading_out(frame: Frame) -> Scenario:
    """Gains 100x weaker than the paper's, starting 3 m outside the circle at 3 m/s:
    the robot cannot turn in time and leaves the controller's domain."""
    sc = _rk4_paper(t_final=3.0, dt=1e-4, frame=frame)
    return sc.replace(controller=dict(k2=0.01, k3=0.01, k4=0.01),
                      initial=InitialState(q=(0.0, -3.0, -0.5, 0.0), v=(3.0, 0.0)))


@pytest.mark.parametrize("frame", [Frame.WORLD, Frame.PATH])
def test_leaving_the_domain_stops_the_run(frame):
    res = simulate(weak_gains_heading_out(frame))
    assert res.status is RunStatus.DOMAIN_ERROR and not res.ok
    assert res.reason.split(":")[0] in ("SteeringError", "HeadingError", "OutsideTubeError",
                                        "CurvatureError")
    assert "outside the controller's domain" in res.reason
    assert res.t[-1] < 3.0 and res.metadata["t_end"] < 3.0
    # Nothing after the stop, nothing non-finite before it.
    for name in res.channels:
        assert np.isfinite(res[name]).all(), name
    # The last recorded sample is the last accepted state, inside the domain.
    assert abs(res["beta"][-1]) < math.pi / 2 and abs(res["theta"][-1]) < math.pi / 2
    assert res.t[-1] == pytest.approx(res.metadata["t_end"])


@pytest.mark.parametrize("frame", [Frame.WORLD, Frame.PATH])
def test_sampled_run_ends_at_the_last_sample_inside(frame):
    """The paper's law at Ts = 5 ms leaves the domain at its 10th sample (t = 45 ms): the
    run ends at the 9th (40 ms, off the 15 ms recording grid), which is recorded with
    the torque it applied, and t_end is its time, not that of the rejected state."""
    sc = Scenario.paper(t_final=1.0, dt=1e-4, frame=frame).replace(
        controller=ControllerParams.paper().with_variant(LawVariant.PAPER),
        integration=dict(mode=Mode.SAMPLED, Ts=5e-3, record_interval=1.5e-2))
    res = simulate(sc)
    assert res.status is RunStatus.DOMAIN_ERROR and "|beta| < pi/2" in res.reason
    np.testing.assert_allclose(res.t, [0.0, 0.015, 0.03, 0.04], atol=1e-12)
    assert res.metadata["t_end"] == pytest.approx(0.04)
    assert abs(res["beta"][-1]) < math.pi / 2 and np.isfinite(res["tau2"][-1])


def test_sampled_data_holds_torques_and_converges_to_continuous():
    """ZOH of the torques over Ts, estimates advanced by est_next: first order in Ts.
    With Ts = dt the sampled loop approaches the continuous one as Ts halves
    (0.2 s horizon, before the chatter window of t ~ 0.3-0.45 s).  The paper's law:
    the sampled variant's boundary layer depends on Ts itself (tests/test_sampled.py)."""
    base = _rk4_paper(t_final=0.2, dt=1e-5).replace(
        integration=dict(record_interval=4e-4),
        controller=ControllerParams.paper().with_variant(LawVariant.PAPER))
    cont = simulate(base)
    errs = []
    for Ts in (4e-5, 2e-5):
        sc = base.replace(integration=dict(mode=Mode.SAMPLED, dt=Ts, Ts=Ts))
        res = simulate(sc)
        assert res.status is RunStatus.COMPLETED, res.reason
        np.testing.assert_allclose(res.t, cont.t, atol=1e-12)
        errs.append(np.max(np.abs(res["d"] - cont["d"])))
    assert errs[1] < 0.7 * errs[0] and errs[1] < 1e-4


@pytest.mark.parametrize("variant", [LawVariant.PAPER, LawVariant.SAMPLED])
def test_sampled_data_at_1khz_stays_in_a_ball(variant):
    """A 1 kHz digital controller (plant at 0.1 ms): with the paper's law the steering
    torque chatters (Ts is far above the boundary layer's limit, flagged by the
    stiffness estimate); the sampled variant's layer is resolved.  Either way the
    tracking errors settle within a few mm."""
    sc = _rk4_paper(t_final=3.0, dt=1e-4).replace(
        integration=dict(mode=Mode.SAMPLED, Ts=1e-3, record_interval=None),
        controller=ControllerParams.paper().with_variant(variant))
    res = simulate(sc)
    assert res.status is RunStatus.COMPLETED, res.reason
    assert np.allclose(np.diff(res.t), 1e-3)
    assert res.metadata["stiffness"]["resolved"] is (variant is LawVariant.SAMPLED)
    late = res.t >= 2.0
    assert np.max(np.abs(res["d"][late])) < 0.01 and np.max(np.abs(res.v1_error[late])) < 0.02
    (b_l, b_u), (c_l, c_u) = res.metadata["estimate_bounds"]
    assert b_l <= res.extremum("bhat")[0] and res.extremum("bhat")[1] <= b_u
    assert c_l <= res.extremum("chat")[0] and res.extremum("chat")[1] <= c_u
    assert res.metadata["steps"] == 30_000


def test_uncertainty_enters_the_plant_and_is_rejected():
    """Friction + a sinusoidal disturbance (bounded, not in the model the controller
    assumes): the recorded generalized forces are those of the scenario and the
    robust term still keeps d within 2 cm after the transient."""
    fr = Friction(coulomb=(0.2, 0.05), viscous=(0.1, 0.02), limit=(2.0, 1.0))
    dist = TorqueDisturbance(amplitude=(0.3, 0.05), frequency=(0.5, 2.0))
    sc = _rk4_paper(t_final=4.0, dt=4e-5).replace(friction=fr, disturbance=dist)
    res = simulate(sc)
    assert res.status is RunStatus.COMPLETED, res.reason
    expect = np.array([np.add(dist(t), fr(v1, v2)) for t, v1, v2 in
                       zip(res.t, res["v1"], res["v2"], strict=True)])
    np.testing.assert_allclose(res["tau_dist1"], expect[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res["tau_dist2"], expect[:, 1], rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(res["d"][res.t >= 3.0])) < 0.02


def test_user_disturbance_and_frames_agree_with_it():
    def bias(t, beta, v1, v2):
        return 0.5, -0.1

    sc = _rk4_paper(t_final=0.2, dt=2e-5)
    w = simulate(sc, disturbance=bias)
    p = simulate(sc.replace(integration=dict(frame=Frame.PATH)), disturbance=bias)
    np.testing.assert_array_equal(w["tau_dist1"], 0.5)
    np.testing.assert_array_equal(p["tau_dist2"], -0.1)
    assert frame_agreement(w, p)["d"] < 1e-9  # smooth part of the transient: RK4 accuracy


def test_time_varying_speed_reference_is_fed():
    sc = _rk4_paper(t_final=0.5, dt=1e-4).replace(
        speed=SpeedProfile(kind="sinusoid", v=3.0, amplitude=0.5, period=0.4))
    res = simulate(sc)
    assert res.status is RunStatus.COMPLETED, res.reason
    w = 2 * math.pi / 0.4
    np.testing.assert_allclose(res["v1_ref"], 3.0 + 0.5 * np.sin(w * res.t), atol=1e-12)
    np.testing.assert_allclose(res["v1_ref_dot"], 0.5 * w * np.cos(w * res.t), atol=1e-12)


def test_prebuilt_objects_must_match_the_scenario():
    sc = _rk4_paper(t_final=0.01, dt=1e-3)
    ctrl, plant = Controller(sc.controller), Plant(sc.robot)
    assert simulate(sc, controller=ctrl, plant=plant).ok
    with pytest.raises(ValueError, match="robot"):
        simulate(sc, plant=Plant(RobotParams(m=2.0, I=1.0, l=1.3, r=0.4)))
    with pytest.raises(ValueError, match="controller"):
        simulate(sc.replace(controller=dict(k2=2.0)), controller=ctrl)


def test_initial_pose_in_the_world_frame():
    """pose = (x, y, psi) with beta: the same start as the paper's q(0)."""
    sc = _rk4_paper(t_final=0.05, dt=1e-4)
    by_pose = sc.replace(initial=InitialState(pose=(4.0, 0.0, math.pi / 2 - 0.7328),
                                              beta=-0.041, bhat=0.91, chat=2.0))
    a, b = simulate(sc), simulate(by_pose)
    for name in ("x", "y", "psi", "d", "theta", "beta", "v1"):
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-12)


def test_stiffness_covers_the_whole_run_after_the_transient():
    """A corner in the first half of the run (the old estimate looked at the second half
    only) sets the step limit; the initial transient does not; a run that never leaves
    its transient is not assessed (no "needs dt < 4e-17 s")."""
    from runtime.sim.loop import stiffness
    from runtime.sim.result import SimResult

    sc = Scenario.paper(t_final=10.0)
    t = np.linspace(0.0, 10.0, 10001)
    d = np.where(t < 0.6, 1.0 - t, 0.001)
    chi = np.full_like(t, 15.0)
    chi[t < 0.5] = 600.0                      # the initial transient's chatter window
    chi[(t > 3.0) & (t < 3.2)] = 120.0        # a hairpin at t = 3 s
    ch = {"d": d, "theta": np.zeros_like(t), "v1": np.full_like(t, 3.0),
          "v1_ref": np.full_like(t, 3.0), "chi": chi}
    s = stiffness(SimResult(t, ch, "completed"), sc)
    assert s["assessable"] and s["transient_end"] == pytest.approx(1.5 * 0.6, abs=2e-3)
    assert s["chi_max_late"] == 120.0 and 3.0 < s["t_chi_max"] < 3.2
    assert s["rk4_dt_limit"] == pytest.approx(2.785 / ((1 + 120**2 / 0.1) / 0.05))
    assert not s["resolved"]  # 20 us against a ~9.7 us limit
    short = SimResult(t[:300], {k: v[:300] for k, v in ch.items()}, "completed")
    s = stiffness(short, sc)
    assert not s["assessable"] and s["resolved"] is None and "transient" in s["why"]
