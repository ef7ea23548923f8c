"""The sampled-data variant (derive/step4.py, docs/sampled-data.md): the paper's law at
Ts = 0, the robust gain it promises per sample, Section V at 10 ms where the paper's law
leaves the domain, the computation delay, the study's rows."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from runtime import Controller, ControllerParams, LawVariant, NonFiniteInputError, random_inputs
from runtime.sim.loop import simulate
from runtime.sim.result import RunStatus
from runtime.sim.scenario import Scenario, scenario_from_dict
from runtime.studies.sampled import TARGETS, build, run_metrics, scenario

PAPER = ControllerParams.paper()


@pytest.fixture(scope="module")
def laws():
    return {v: Controller(PAPER.with_variant(v)) for v in LawVariant}


def _batch(ctrl, pts, Ts):
    return ctrl.batch(**pts, Ts=Ts, threads=1)


def test_at_ts_zero_the_variants_are_the_papers_law(laws):
    """Ts = 0 (continuous time): the sampled variant's torques and update laws are the
    paper's bit for bit (max(delta2, kappa chi^2 * 0 / J_lo) = delta2 exactly)."""
    pts = random_inputs(PAPER, 2000, np.random.default_rng(11))
    ref = _batch(laws[LawVariant.PAPER], pts, 0.0)
    got = _batch(laws[LawVariant.SAMPLED], pts, 0.0)
    assert ref.ok.all() and got.ok.all()
    np.testing.assert_array_equal(got.tau, ref.tau)
    np.testing.assert_array_equal(got.est_dot, ref.est_dot)
    np.testing.assert_array_equal(got.column("delta2_eff1"), np.full(2000, PAPER.delta2))


def test_robust_gain_per_sample_is_bounded(laws):
    """At Ts > 0 the robust gain chi^2 / delta2_eff,i never exceeds J_lo,i / (kappa Ts):
    J_lo,1 = Psi11^2 m_min chat / c_u, J_lo,2 = Is_min (derive/step4.py); the paper's
    law (kappa_ts = 0) ignores Ts."""
    pts = random_inputs(PAPER, 2000, np.random.default_rng(12))
    k = PAPER
    c_u = 1 / k.r_min
    for Ts in (1e-3, 1e-2):
        out = _batch(laws[LawVariant.SAMPLED], pts, Ts)
        assert out.ok.all()
        chi = out.column("chi")
        d, theta = pts["q"][:, 1], pts["q"][:, 2]
        psi11 = (1 - pts["path"][:, 0] * d) / np.cos(theta)
        j_lo = (psi11**2 * k.m_min * pts["est"][:, 1] / c_u, np.full(len(d), k.Is_min))
        for i in (0, 1):
            gain = chi**2 / out.column(f"delta2_eff{i + 1}")
            assert np.all(gain <= j_lo[i] / (k.kappa_ts * Ts) * (1 + 1e-12)), (Ts, i)
        paper = _batch(laws[LawVariant.PAPER], pts, Ts)
        np.testing.assert_array_equal(paper.tau, _batch(laws[LawVariant.PAPER], pts, 0.0).tau)


def _section_v(variant: LawVariant, Ts: float, delay: int, t_final: float = 6.0):
    return scenario(Scenario.paper(t_final=t_final), variant=variant, Ts=Ts, delay=delay)


@pytest.mark.parametrize("delay", [0, 1])
def test_section_v_at_10_ms(delay):
    """100 Hz ZOH (plant in 250 us substeps), 6 s: the sampled variant completes with
    max |d| after 5 s = 5.43 mm (target 6 mm; the continuous law settles at 5.36 mm),
    smooth steering torque and |tau2| <= 7.1 N m; the paper's law leaves the domain
    within 0.1 s (its robust gain ~chi^2/delta2 = 3e3 resolves nothing at 10 ms)."""
    sampled = run_metrics(_section_v(LawVariant.SAMPLED, 1e-2, delay))
    assert sampled["completed"], sampled["reason"]
    assert 5.0e-3 < sampled["d_max_late"] <= TARGETS["d_max_late"]
    assert sampled["tau2_tv_late"] <= TARGETS["tau2_tv_late"]
    assert sampled["peak_tau"][1] <= 10.0
    paper = run_metrics(_section_v(LawVariant.PAPER, 1e-2, delay))
    assert not paper["completed"] and paper["t_end"] < 0.1, paper


def test_one_sample_delay_applies_the_previous_torque():
    """delay_samples = 1: the torque computed from x_k (the diagnostic tau_raw, no limits)
    is the one recorded as applied at t_{k+1}; zero before the first arrives."""
    sc = _section_v(LawVariant.SAMPLED, 1e-3, 1, t_final=0.05)
    res = simulate(sc)
    assert res.status is RunStatus.COMPLETED
    assert res["tau1"][0] == 0.0 and res["tau2"][0] == 0.0
    np.testing.assert_array_equal(res["tau1"][1:], res["tau_raw1"][:-1])
    np.testing.assert_array_equal(res["tau2"][1:], res["tau_raw2"][:-1])
    undelayed = simulate(_section_v(LawVariant.SAMPLED, 1e-3, 0, t_final=0.05))
    np.testing.assert_array_equal(undelayed["tau1"], undelayed["tau_raw1"])
    with pytest.raises(ValueError, match="delay_samples.*only used with mode = 'sampled'"):
        Scenario.paper().replace(integration=dict(delay_samples=1))


def test_scenario_variant_and_torque_limit_keys():
    base = {"path": {"type": "circle", "radius": 5.0}, "speed": {"v": 3.0},
            "initial": {"q": [0.0, 1.0, -0.7328, -0.041]},
            "integration": {"t_final": 1.0, "mode": "sampled", "Ts": 1e-3, "dt": 2.5e-4,
                            "delay_samples": 1}}
    sc = scenario_from_dict({**base, "controller": {"preset": "paper", "variant": "paper",
                                                    "tau_max": [100.0, math.inf]}})
    assert sc.controller.kappa_ts == 0.0 and sc.controller.k_b == 0.0
    assert sc.controller.tau_max == (100.0, None)  # inf (or "none"): no limit
    assert sc.integration.delay_samples == 1
    again = scenario_from_dict(sc.to_dict())
    assert again == sc
    with pytest.raises(ValueError, match="controller.variant = 'fast': must be one of"):
        scenario_from_dict({**base, "controller": {"preset": "paper", "variant": "fast"}})
    with pytest.raises(ValueError, match="controller.tau_max"):
        scenario_from_dict({**base, "controller": {"preset": "paper", "tau_max": 5.0}})


def test_guard_accepts_inf_only_for_the_limits():
    """tau_max = +inf (or None) means no limit (the default); a finite limit binds and holds the
    update laws; +inf anywhere else is still a non-finite input."""
    point = dict(q=(0.0, 1.0, -0.7328, -0.041), v=(0.0, 0.0), est=(0.91, 2.0, 0.0, 0.0),
                 ref=(3.0, 0.0), path=(0.2, 0.0, 0.0, 0.0))
    free = Controller(PAPER).evaluate(**point)
    assert free.limited1 == 0 and free.limited2 == 0
    lim = Controller(dataclasses.replace(PAPER, tau_max=(math.inf, 1.0))).evaluate(**point)
    assert abs(lim.tau[1]) == 1.0 < abs(free.tau[1]) and lim.limited2 == 1
    assert lim.bhat_dot == 0.0 and lim.chat_dot == 0.0  # conditional adaptation
    with pytest.raises(NonFiniteInputError, match=r"v\.v1 = inf"):
        Controller(PAPER).evaluate(**{**point, "v": (math.inf, 0.0)})


def test_study_rows_have_the_issues_keys():
    rep = build(t_final=0.5, corners=False, periods=(1e-2,), check=False, jobs=1)
    assert len(rep["rows"]) == 4  # 2 laws x 2 delays
    keys = {"variant", "Ts", "delay_samples", "robot", "completed", "d_max_late",
            "theta_max_late", "peak_tau", "tau2_tv_late", "t_ball"}
    for row in rep["rows"]:
        assert keys <= set(row) and len(row["peak_tau"]) == 2
        assert row["robot"]["l"] == 1.3 and row["Ts"] == 1e-2
    by = {(r["variant"], r["delay_samples"]): r for r in rep["rows"]}
    assert by[("sampled", 1)]["completed"] and not by[("paper", 1)]["completed"]
