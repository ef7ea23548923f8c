"""Robustness campaign: the quick campaign's report, the hooks, and the paper's claim."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from runtime import ControllerParams
from runtime.sim.hooks import HookedController, Hooks
from runtime.studies.robustness import Ball, Campaign, Group, main, mc_cases, time_to_ball, u1_error

QUICK = Campaign.quick()
RUN_FIELDS = ("index", "group", "path", "l", "r", "m", "I", "q0", "v0", "est0", "chi0",
              "stays_in_domain", "exit", "reason", "t_end", "final_abs_d", "final_abs_theta",
              "final_abs_u1_error", "final_abs_v1_error", "late_max_abs_d", "bhat_range",
              "chat_range", "peak_abs_tau", "time_to_ball", "in_ball", "finite")


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("robustness")
    assert main(["--out", str(out), "--quick"]) == 0
    return out, json.loads((out / "report.json").read_text())


def test_report_has_one_entry_per_run_with_the_fields(campaign):
    out, rep = campaign
    runs = rep["runs"]
    assert len(runs) == QUICK.n_paper_ic + 2 * QUICK.n_domain
    assert [r["index"] for r in runs] == list(range(len(runs)))
    for r in runs:
        missing = [f for f in RUN_FIELDS if f not in r]
        assert not missing, (r["index"], missing)
    assert {r["group"] for r in runs} == {g.value for g in Group}
    assert (out / "summary.md").read_text().startswith("# Robustness campaign summary")


def test_failures_are_kept_with_their_reason(campaign):
    _, rep = campaign
    failed = [r for r in rep["runs"] if not r["stays_in_domain"]]
    # Seeded: the quick campaign's domain strata do contain runs the reference integrator
    # cannot follow (chi(0) of 1e3-1e20) or that leave the domain; they must be reported,
    # with their status, not dropped or counted as exits.
    assert failed
    for r in failed:
        assert r["status"] in ("solver_failure", "domain_error", "nonfinite"), r["status"]
        assert r["exit"]["reason"] and r["exit"]["time"] >= 0, r
        assert r["exit"]["message"] in r["reason"]
        assert ("not established" in r["reason"]) == (r["status"] == "solver_failure")
        assert not r["in_ball"]
    agg = rep["monte_carlo"]["aggregate"]["all"]
    assert agg["left_domain"] + agg["solver_failure"] == len(failed)
    assert sum(agg["exits_by_reason"].values()) == len(failed)
    assert rep["monte_carlo"]["tolerance_check"]["status_changes"] == 0


def test_sweep_outputs_exist(campaign):
    out, rep = campaign
    assert set(rep["sweeps"]) == set(QUICK.sizes)
    for eff, sizes in QUICK.sizes.items():
        sw = rep["sweeps"][eff]
        assert len(sw["points"]) == len(sizes)
        assert set(sw["lost"]) == {"last_size_in_ball", "first_size_out_of_ball",
                                   "first_size_leaving_domain"}
        for p in sw["points"]:
            assert p["status"] and "late_max_abs_d" in p
        # closed-form forces in continuous time on the reference, the rest sampled
        want = "cvodes" if eff in ("disturbance", "friction") else "rk4"
        assert all(p["integrator"] == want for p in sw["points"]), (eff, sw["points"][0])
    assert set(rep["design"]) == set(QUICK.design)
    for name in rep["figures"]:
        assert (out / name).stat().st_size > 1000, name
    assert "sweep_sampling.png" in rep["figures"] and "long_run.png" in rep["figures"]
    lr = rep["long_run"]
    assert lr["status"] == "completed" and lr["all_finite"] and lr["estimates_in_intervals"]


def test_paper_initial_state_enters_the_ball_for_every_sampled_robot(campaign):
    """Theorem 2 from the paper's q(0): every sampled l, r, m, I ends in the ball.

    The ball (5 cm, 0.05 rad, 5 cm/s) is ~10x the paper scenario's steady state and
    ~3x its largest value over the sampled robots (|b - b0| up to 0.34, the error
    grows about linearly in it); the settling takes ~1.1 s, inside the 3 s horizon.
    """
    _, rep = campaign
    paper = [r for r in rep["runs"] if r["group"] == Group.PAPER_IC.value]
    assert paper
    (bl, bu), (cl, cu) = ControllerParams.paper().estimate_bounds
    for r in paper:
        assert r["stays_in_domain"] and r["in_ball"], r["reason"]
        assert r["time_to_ball"] < 2.0
        assert bl <= r["bhat_range"][0] <= r["bhat_range"][1] <= bu
        assert cl <= r["chat_range"][0] <= r["chat_range"][1] <= cu


def test_cases_are_seeded_and_span_the_domain():
    a, b = mc_cases(QUICK), mc_cases(QUICK)
    assert a == b
    R = ControllerParams.paper().R
    for g, k in a:
        if g is Group.PAPER_IC:
            assert k.q0 == (0.0, 1.0, -0.7328, -0.041)
        else:
            assert abs(k.q0[1]) <= 0.8 * R and max(abs(k.q0[2]), abs(k.q0[3])) <= 1.2
        assert 0.8 <= k.robot.l <= 1.4 and 0.2 <= k.robot.r <= 0.6
        assert 0.5 <= k.robot.m <= 2 and 0.5 <= k.robot.I <= 2
        assert k.controller == ControllerParams.paper()  # never sees the sampled robot


def test_ball_and_time_to_ball():
    t = np.arange(5.0)
    assert time_to_ball(t, np.array([False, True, False, True, True])) == 3.0
    assert time_to_ball(t, np.ones(5, bool)) == 0.0
    assert math.isnan(time_to_ball(t, np.array([True, True, True, True, False])))
    with pytest.raises(ValueError, match="ball.d"):
        Ball(d=0.0)
    # The law regulates u1, not v1: at the paper's steady state d = -5.356 mm, theta ~ 0,
    # u1 = v1* exactly when v1 - v1* = v1* ((1 - curv d) / cos(theta) - 1) = +3.214 mm/s.
    v1 = 3.0 * (1 - 0.2 * -5.356e-3)
    assert u1_error(-5.356e-3, 0.0, v1, 0.2, 3.0) == pytest.approx(0.0, abs=1e-15)
    assert v1 - 3.0 == pytest.approx(3.214e-3, rel=1e-3)


def _kernel_call(ctrl, q):
    k = ctrl.kernels[-1] if isinstance(ctrl, HookedController) else ctrl.kernel()
    k.q[:], k.v[:], k.est[:] = q, (0, 0), (0.91, 2, 0, 0)
    k.ref[:], k.path[:] = (3, 0), (0.2, 0, 0, 0)
    assert k() == 0
    return k


def test_hooks_saturate_and_add_noise_to_the_measurement_only():
    p = ControllerParams.paper()
    q = (0.0, 1.0, -0.7328, -0.041)
    plain = _kernel_call(HookedController(p, hooks=Hooks()), q)
    tau = plain.tau.copy()
    assert np.abs(tau).max() > 1.0
    sat = _kernel_call(HookedController(p, hooks=Hooks(torque_limit=1.0)), q)
    np.testing.assert_array_equal(sat.tau, np.clip(tau, -1, 1))
    assert sat.saturated_calls == 1 and sat.peak_demand == pytest.approx(np.abs(tau))
    noisy = _kernel_call(HookedController(p, hooks=Hooks(noise_sigma=(0, 0.01, 0, 0, 0, 0),
                                                         seed=1)), q)
    assert list(noisy.q) == list(q)  # what the loop wrote (the truth) is untouched
    assert noisy.inner.q[1] != q[1] and noisy.tau[0] != tau[0]
    for bad in (dict(noise_sigma=(1.0,) * 5), dict(noise_hold=0), dict(torque_limit=-1.0)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            Hooks(**bad)
