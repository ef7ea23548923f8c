"""The offset-free law in derive/: its update law, its inertness, its steady state, its audit.

docs/offset-free-law.md states the law: delta1 = 0 (adaptation by projection alone),
the R_b damping, and estimates what of a constant part w0 of the unknown dynamics per
velocity channel with their own projection, chi raised by sup ||w0||. Here: the update
law is what the derivation solves (-gamma_w u~), the compensation at gamma_w = w_max = 0
is the law without it to the bit, delta1 = 0 is a continuous limit, the sampled-data
gain cap is inert at Ts = 0, every steady state on a circle is exact (d = 0, bhat = 1/l)
and approached (eigenvalues), and the short seeded adversarial search finds no state
above the law's bound while it finds its negative control (update law sign-flipped)
violated.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from derive import audit_search as A
from derive.audit import audit_parameters, closed_loop_function
from derive.checks import mp_function, random_points
from derive.config import LAW_VARIANTS, DeriveConfig, HFunction, car_bounds, gamma_w1, gamma_w2
from derive.controller import DIAG_NAMES, build_controller
from derive.steady_state import equilibrium
from derive.step4 import derive_torque_law, offset_norm_bound

SECTION_V = [1.0, 1.0, 0.05, 1.3, 0.4, 0.0]


@pytest.fixture(scope="module")
def without_offset():
    return build_controller(DeriveConfig(h=HFunction.TAN), offset=False)


def _params(build, **overrides):
    return audit_parameters(build, 0.0, overrides)


def _random_call(rng, build, p, est=None):
    q = [rng.uniform(0, 30), rng.uniform(-3, 3), rng.uniform(-1.3, 1.3),
         rng.uniform(-1.3, 1.3)]
    est = est if est is not None else [rng.uniform(1 / 1.4, 1 / 0.8),
                                       rng.uniform(1 / 0.6, 1 / 0.2), 0.0, 0.0]
    return dict(q=q, v=[rng.normal(0, 3), rng.normal(0, 1)], est=est,
                ref=[rng.uniform(0.5, 5), rng.normal()],
                path=[rng.uniform(-0.19, 0.19), *rng.normal(0, 0.05, 3)], p=p)


def test_update_law_is_solved_to_minus_gamma_u_tilde(bs_tan):
    # At Ts = 0 the sampled-data factor is 1: the derived rate is -gamma_w,i u~_i
    # (by value at 50 digits: the expression holds alpha5, too large to simplify).
    tl = derive_torque_law(bs_tan, car_bounds())
    rng = np.random.default_rng(6)
    for i, g in enumerate((gamma_w1, gamma_w2)):
        diff = mp_function(tl.what_rate_full[i] + g * tl.u_tilde[i], car_bounds().params)
        scale = mp_function(g * tl.u_tilde[i], car_bounds().params)
        for pt in random_points(4, 6):
            pt.update({gamma_w1: rng.uniform(1, 1e4), gamma_w2: rng.uniform(1, 1e4)})
            pt.update(zip(car_bounds().params, (2.0, 2.0, 0.1, 0.3), strict=True))
            assert abs(diff(pt)) <= 1e-40 * max(1, abs(scale(pt)))


def test_offset_bound_is_the_largest_norm_over_the_box():
    w1, w2 = sp.symbols("w1 w2", nonnegative=True)
    W = offset_norm_bound(sp.Matrix([-w1, -w2]), sp.Matrix([w1, w2]))
    assert sp.simplify(W - sp.sqrt(w1**2 + w2**2)) == 0
    # An asymmetric box: the farthest vertex.
    W = offset_norm_bound(sp.Matrix([-1, -3]), sp.Matrix([2, 1]))
    assert W == sp.sqrt(13)


@pytest.mark.parametrize("variant", ["paper", "sampled", "corrected"])
def test_inert_compensation_is_the_law_without_it_to_the_bit(build_tan, without_offset,
                                                              variant):
    # gamma_w = w_max = 0 (every variant but offset_free) and what = 0 give exactly the
    # torques, rates and diagnostics of the same derivation without the compensation.
    values = dict(LAW_VARIANTS[variant])
    p = _params(build_tan, **values, g_slope_max=0.3)
    rng = np.random.default_rng(7)
    for Ts in (0.0, 1e-3):
        for _ in range(40):
            args = _random_call(rng, build_tan, p)
            a, b = build_tan.controller(**args, Ts=Ts), without_offset.controller(**args, Ts=Ts)
            for k in ("tau", "est_dot", "est_next", "diag"):
                x, y = np.array(a[k]).ravel(), np.array(b[k]).ravel()
                np.testing.assert_array_equal(x, y, err_msg=f"{variant} {k} Ts={Ts}")
            assert np.all(np.array(a["est_dot"])[2:] == 0)


def test_delta1_zero_is_the_continuous_limit(build_tan):
    # The leakage symbol keeps its positive assumption; the law is continuous at 0.
    rng = np.random.default_rng(8)
    values = dict(LAW_VARIANTS["offset_free"])
    for _ in range(30):
        est = [rng.uniform(1 / 1.4, 1 / 0.8), rng.uniform(1 / 0.6, 1 / 0.2),
               rng.uniform(-2, 2), rng.uniform(-0.5, 0.5)]
        base = _random_call(rng, build_tan, None, est)
        outs = []
        for d1 in (0.0, 1e-13):
            base["p"] = _params(build_tan, **{**values, "delta1": d1})
            outs.append(build_tan.controller(**base, Ts=0))
        for k in ("tau", "est_dot"):
            x, y = (np.array(o[k]).ravel() for o in outs)
            assert np.all(np.isfinite(x))
            np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-9)


def test_sampled_gain_cap_is_inert_at_Ts_zero_and_bounds_the_integrator(build_tan):
    values = dict(LAW_VARIANTS["offset_free"])
    p = _params(build_tan, **values)
    gw = np.array([values["gamma_w1"], values["gamma_w2"]])
    ix = {n: DIAG_NAMES.index(n) for n in ("u_tilde1", "u_tilde2", "chi", "delta2_eff1",
                                          "delta2_eff2")}
    rng = np.random.default_rng(9)
    for _ in range(30):
        est = [rng.uniform(1 / 1.4, 1 / 0.8), rng.uniform(1 / 0.6, 1 / 0.2), 0.3, -0.1]
        args = _random_call(rng, build_tan, p, est)
        out = build_tan.controller(**args, Ts=0)
        dg = np.array(out["diag"]).ravel()
        ut = dg[[ix["u_tilde1"], ix["u_tilde2"]]]
        # Ts = 0: exactly the derived rate.
        np.testing.assert_array_equal(np.array(out["est_dot"]).ravel()[2:], -gw * ut)
        # Ts > 0: gamma_eff Ts < g / kappa_ts, g = kp_ii + chi^2/(chi |u~| + delta2_eff,i).
        Ts = 0.01
        out = build_tan.controller(**args, Ts=Ts)
        rate = np.array(out["est_dot"]).ravel()[2:]
        dg = np.array(out["diag"]).ravel()
        g = 1.0 + dg[ix["chi"]] ** 2 / (dg[ix["chi"]] * np.linalg.norm(ut)
                                       + dg[[ix["delta2_eff1"], ix["delta2_eff2"]]])
        assert np.all(np.abs(rate) <= gw * np.abs(ut) * (1 + 1e-12))
        assert np.all(np.abs(rate) * Ts <= g * np.abs(ut) / values["kappa_ts"] * (1 + 1e-9))


@pytest.mark.parametrize("l", [1.3, 1.4])
def test_steady_state_on_a_circle_is_exact_and_approached(build_tan, l):
    values = dict(LAW_VARIANTS["offset_free"])
    params = dict(zip(build_tan.params, _params(build_tan, **values), strict=True))
    truth = [*SECTION_V[:3], l, *SECTION_V[4:]]
    # A friction force of 0.5 N on v1 (what the 1 kHz scenario's friction gives at 3 m/s).
    ss = equilibrium(build_tan, params, truth, [-0.5, 0.0], 0.2, 3.0, 2.0)
    # d = theta = 0, v1 = v1*, bhat = 1/l: the right-hand side vanishes to rounding
    # (the largest entry is gamma_w u~ with u~ at rounding level).
    assert ss.rhs_max < 1e-10
    assert ss.state["bhat"] == 1 / l and ss.state["d"] == 0 and ss.state["v1"] == 3.0
    assert abs(ss.state["what1"]) < params["w_max1"]  # inside the box: the law holds it
    ev = np.array(ss.eigenvalues)
    # One zero eigenvalue (the family of steady states along chat), the others in the
    # open left half-plane: the steady state is approached exponentially along the rest.
    zero = np.abs(ev) < 1e-9
    assert zero.sum() == 1
    assert np.all(ev[~zero].real < -0.1)


def test_the_paper_law_has_no_steady_state_at_d_zero(build_tan):
    # The same state under the corrected law (delta1 = 0.1): the leakage moves bhat.
    values = dict(LAW_VARIANTS["corrected"])
    params = dict(zip(build_tan.params, _params(build_tan, **values), strict=True))
    ss = equilibrium(build_tan, params, SECTION_V, [0.0, 0.0], 0.2, 3.0, 2.0)
    assert ss.rhs_largest[0] == "bhat"
    assert math.isclose(ss.rhs_largest[1], -params["delta1"] * (1 / 1.3 - params["b0"]),
                        rel_tol=1e-9)


def test_projection_term_is_never_positive(build_tan):
    # What the projection of what adds to dV5/dt, w_tilde' (what_dot - rate) / gamma_w,
    # is <= 0 whenever w0 is in the box: at the bounds, rates pointing out.
    law = A.offset_free_law()
    f = closed_loop_function(build_tan, offset=True)
    p = A.base_parameters(build_tan, 0.0, law)
    pn = dict(zip(build_tan.params, p, strict=True))
    rng = np.random.default_rng(10)
    seen = 0
    for _ in range(60):
        wm = np.array([pn["w_max1"], pn["w_max2"]])
        what = wm * rng.choice([-1.0, 1.0], 2)
        args = _random_call(rng, build_tan, p, [0.9, 2.0, *what])
        out = f(args["q"], args["v"], args["est"], [3.0, 0.0], args["path"], p, SECTION_V,
                [0.1, 0.0], list(wm * rng.uniform(-1, 1, 2)))
        proj = float(out[-1])
        assert proj <= 0
        seen += proj < 0
    assert seen > 0


@pytest.fixture(scope="module")
def quick_offset_free(build_tan):
    laws = [A.offset_free_law(), A.offset_free_law(offset_sign=-1.0)]
    res = A._jsonable(A.run_audit(A.SearchSettings.quick(), laws=laws, build=build_tan))
    return {e["law"]: e for e in res["results"]}


def test_offset_free_search_finds_no_state_above_its_bound(quick_offset_free):
    e = quick_offset_free["offset_free"]
    assert e["lambda_form"] == "derived" and e["n_starts"] == 8
    assert e["n_resolved"] == e["n_starts"] and e["n_violations"] == 0
    assert e["worst_excess"] < 0
    dec = e["decomposition"]
    assert dec["young_gap"] <= 0 and dec["slack15"] >= 0 and dec["proj_w"] <= 0
    total = dec["R_b"] + dec["R_lambda"] + dec["damping"] + dec["proj_w"] - dec["slack"]
    assert math.isclose(total, e["worst_excess"], rel_tol=1e-9, abs_tol=1e-12)
    assert e["worst_state"]["p_delta1"] == 0


def test_offset_free_negative_control_is_violated(quick_offset_free):
    e = quick_offset_free["offset_free_negative_control"]
    # The update law of what sign-flipped: its cross term 2 u~' (what - w0) is not
    # covered; the seeded search finds it far above the precision filter.
    assert e["n_violations"] > 0 and e["worst_excess"] > 1.0
    assert math.isclose(e["mp_check_70_digits"], e["worst_excess"], rel_tol=1e-9)


def test_offset_law_has_its_own_search_space(build_tan):
    names = A._var_names(A.offset_free_law())
    assert {"what1_frac", "w01_frac", "force_frac"} <= set(names)
    # The other laws' search is unchanged (the same variables, so the same seeds).
    assert not {"what1_frac", "w01_frac"} & set(A._var_names(A.corrected_law()))
    with pytest.raises(ValueError, match="offset_sign"):
        A.Law("x", offset_sign=-1.0)
    fams = {f.name: f for f in A.families(A.offset_free_law())}
    for fam in fams.values():
        lo, hi = fam.bounds(names)
        i = names.index("delta1")
        assert lo[i] == hi[i] == 0.0  # pinned in every family
