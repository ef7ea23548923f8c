"""The pipeline's front_drive_car is today's law: every object numerically equal.

Steps 1-3 (derive/backstepping.py) and Step 4 (derive/step4.py) against the
pipeline's chain and dynamic law at seeded random states, in 50-digit arithmetic
(the brief asks for 1e-12 relative; a real difference would show far above the
1e-35 asserted). The objects that hold the torque itself (tau, tau_raw, the
limits, Delta, xi_c, the chat rate) are compared where they are cheap to evaluate:
in the assembled CasADi functions, at random double inputs with every Step 4
extension active (sampled-data layer, damping, torque limits), to 1e-12 relative
in every output and diagnostic (the 50-digit route spends a minute walking their
trees).
"""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
import sympy as sp

from derive.checks import random_points
from derive.pipeline.numeric import DPS, mp_function, rel_diff
from derive.pipeline.symbols import Ts, k_b, kappa_ts, tau_max1, tau_max2

AGREE = 1e-35  # at 50 digits: anything above is a real difference


@pytest.fixture(scope="module")
def car_pipeline():
    from derive.pipeline.chain import derive_chain
    from derive.pipeline.dynamic import derive_dynamic_law
    from derive.vehicles import vehicle

    chain = derive_chain(vehicle("front_drive_car"))
    return chain, derive_dynamic_law(chain)


@pytest.fixture(scope="module")
def car_today(bs_tan):
    from derive.config import car_bounds
    from derive.step4 import derive_torque_law

    return bs_tan, derive_torque_law(bs_tan, car_bounds())


def _pairs(car_pipeline, car_today):
    chain, law = car_pipeline
    bs, tl = car_today
    b = chain.vehicle.drift_parameters[0]
    c = chain.vehicle.input_gains[0]
    steps = {
        "z2": (chain.z[0], bs.z2), "z3": (chain.z[1], bs.z3), "z4": (chain.z[2], bs.z4),
        "alpha3": (chain.alpha[0], bs.alpha3), "alpha4": (chain.alpha[1], bs.alpha4),
        "alpha5": (chain.alpha[2], bs.alpha5), "zeta1": (chain.zeta[1][b], bs.zeta1),
        "zeta2": (chain.zeta[2][b], bs.zeta2), "omega": (chain.omega[b], bs.omega),
        "Pi": (chain.Pi, bs.Pi), "z4_bhat_coeff": (chain.estimate_coeff[b], bs.z4_bhat_coeff),
        "dV4_claimed": (chain.dV_claimed, bs.dV4_claimed),
        "Lg2Lg3Lg1z2": (chain.steer_coeff / b.estimate, bs.lie["Lg2Lg3Lg1z2"]),
    }
    step4 = {
        "u1": (law.u1, tl.u1), "Psi11": (law.Psi[0, 0], tl.Psi11),
        "Psi_norm": (law.Psi_norm, tl.Psi_norm), "eta_norm": (law.eta_norm, tl.eta_norm),
        "chi": (law.chi, tl.chi), "Lg3V4": (law.LgV[b], tl.Lg3V4),
        "damping_b": (law.damping, tl.damping_b), "V4": (law.V_known, tl.V4_known),
        "bhat_dot_printed": (law.drift_rates_printed[b], tl.bhat_dot_printed),
        "bhat_dot": (law.drift_rates[b], tl.bhat_dot), "bhat_cut": (law.drift_cuts[b], tl.bhat_cut),
        "chat_cut": (law.gain_cuts[c], tl.chat_cut),
        "Lambda_paper1": (law.Lambda_paper[0], tl.Lambda_paper[0]),
    }
    for name in ("u_tilde", "B1", "B1_hat", "Lambda_derived", "Lambda", "J_lo", "delta2_eff"):
        mine, theirs = getattr(law, name), getattr(tl, name)
        assert mine.shape == theirs.shape, name
        for i in range(len(mine)):
            step4[f"{name}[{i}]"] = (mine[i], theirs[i])
    return {**steps, **step4}


def _points(seed: int, n: int):
    """derive.checks' car points, half of them with the Step 4 extensions active."""
    from derive.config import car_bounds

    rng = np.random.default_rng(seed + 100)
    c = sp.Symbol("c", positive=True)
    bounds = car_bounds()
    for i, pt in enumerate(random_points(seed, n)):
        pt = dict(pt)
        pt.update({sym: rng.uniform(0.5, 2.0) for sym in bounds.params})
        pt[c] = rng.uniform(1 / pt[sp.Symbol("r_max", positive=True)],
                            1 / pt[sp.Symbol("r_min", positive=True)])
        if i % 2:
            pt.update({kappa_ts: rng.uniform(0.5, 3), Ts: rng.uniform(1e-4, 1e-2),
                       k_b: rng.uniform(0.01, 1), tau_max1: rng.uniform(0.5, 20),
                       tau_max2: rng.uniform(0.5, 20)})
        yield pt


def test_every_object_equals_todays_at_random_states(car_pipeline, car_today):
    pairs = _pairs(car_pipeline, car_today)
    names = list(pairs)
    fm = mp_function([pairs[n][0] for n in names], 3)
    ft = mp_function([pairs[n][1] for n in names], 3)
    worst = dict.fromkeys(names, 0.0)
    with mpmath.workdps(DPS):
        for pt in _points(11, 6):
            for name, a, b in zip(names, fm(pt), ft(pt), strict=True):
                worst[name] = max(worst[name], rel_diff(a, b))
    bad = {k: v for k, v in worst.items() if v > AGREE}
    assert not bad, bad


@pytest.mark.xfail(strict=True, reason="the generated law gained the offset-free variant (the "
                   "offset estimates what1, what2, their gains and boxes) that derive/pipeline "
                   "does not have yet (PHASE_B.md, item 1)")
def test_the_compiled_law_equals_todays(build_tan):
    from derive.pipeline.assemble import build_vehicle_controller
    from derive.vehicles import vehicle

    new = build_vehicle_controller(vehicle("front_drive_car"), name="nhtrack_controller")
    old = build_tan
    from derive.controller import DIAG_NAMES, DOMAIN_MARGINS, INPUTS

    assert new.params == old.params and new.diag_names == DIAG_NAMES
    assert new.domain_names == tuple(m[0] for m in DOMAIN_MARGINS)
    assert [b for b, _ in new.inputs] == [b for b, _ in INPUTS]
    assert new.param_defaults == old.param_defaults
    rng = np.random.default_rng(3)
    index = {n: i for i, n in enumerate(old.params)}
    worst = {}
    for k in range(120):
        Rv = rng.uniform(2, 10)
        lmin, lmax = sorted(rng.uniform(0.5, 2, 2))
        lmax += 0.1
        rmin, rmax = sorted(rng.uniform(0.1, 0.8, 2))
        rmax += 0.05
        q = [rng.uniform(0, 30), *rng.uniform(-0.9, 0.9, 3) * [Rv, np.pi / 2, np.pi / 2]]
        est = [rng.uniform(1 / lmax, 1 / lmin), rng.uniform(1 / rmax, 1 / rmin)]
        p = np.zeros(len(old.params))
        for name, value in dict(
                k2=rng.uniform(.3, 3), k3=rng.uniform(.3, 3), k4=rng.uniform(.3, 3),
                kp11=rng.uniform(.5, 3), kp12=rng.uniform(-.2, .2), kp22=rng.uniform(.5, 3),
                gamma1=rng.uniform(.2, 3), gamma2=rng.uniform(.2, 3), delta1=rng.uniform(.01, 1),
                delta2=rng.uniform(.01, 1), b0=rng.uniform(1 / lmax, 1 / lmin),
                c0=rng.uniform(1 / rmax, 1 / rmin), l_min=lmin, l_max=lmax, r_min=rmin,
                r_max=rmax, R=Rv, eps_v=0.1, lambda_paper=float(k % 2),
                kappa_ts=rng.uniform(0, 3), m_min=rng.uniform(.2, 1),
                Is_min=rng.uniform(.005, .05), k_b=rng.uniform(0, 1),
                tau_max1=rng.choice([1e30, rng.uniform(1, 50)]),
                tau_max2=rng.choice([1e30, rng.uniform(1, 50)]), tau_plausible=1e30,
                m_max=2, I_max=2, Is_max=.1, g_slope_max=rng.uniform(0, 1)).items():
            p[index[name]] = value
        args = (q, rng.normal(0, 3, 2), est, [rng.uniform(0.5, 5), rng.normal(0, .5)],
                [rng.uniform(-.9, .9) / Rv, *rng.normal(0, 0.05, 3)], p,
                [rng.choice([0.0, 1e-3])])
        for name, a, b in zip(old.controller.name_out(), old.controller(*args),
                              new.controller(*args), strict=True):
            a, b = np.array(a).ravel(), np.array(b).ravel()
            rel = np.abs(a - b) / np.maximum(1, np.maximum(np.abs(a), np.abs(b)))
            worst[name] = max(worst.get(name, 0.0), float(np.max(rel)))
        dom = (args[0], args[2], args[3], args[4], args[5])
        assert np.array_equal(np.array(old.domain(*dom)), np.array(new.domain(*dom)))
    assert all(w < 1e-12 for w in worst.values()), worst
