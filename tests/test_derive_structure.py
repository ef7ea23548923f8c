"""The Lie operator on hand-computed cases and the structural facts the design uses."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from derive.config import R
from derive.model import (
    beta,
    curv,
    curv_syms,
    d,
    kinematic_fields,
    lie_derivative,
    q,
    s,
    substitute_curvature,
    theta,
)


def test_lie_derivative_hand_cases():
    f = kinematic_fields()
    # L_g1 d = (1 - curv d) tan(theta); L_g1 theta = -curv; L_g1 s = 1.
    assert sp.simplify(lie_derivative(d, f.g1) - (1 - curv * d) * sp.tan(theta)) == 0
    assert lie_derivative(theta, f.g1) == -curv
    assert lie_derivative(s, f.g1) == 1
    assert lie_derivative(beta, f.g2) == 1
    # L_g1 of curv(s) d: the chain rule reaches curv'(s) through ds/dt = 1.
    e = lie_derivative(curv * d, f.g1)
    expected = sp.Derivative(curv, s) * d + curv * (1 - curv * d) * sp.tan(theta)
    assert sp.simplify(e - expected) == 0
    # A product rule case: L_g3 (theta^2 beta) = 2 theta beta (1 - curv d) tan(beta)/cos(theta).
    e = lie_derivative(theta**2 * beta, f.g3)
    assert sp.simplify(e - 2 * theta * beta * (1 - curv * d) * sp.tan(beta) / sp.cos(theta)) == 0


def test_lie_derivative_rejects_bad_field():
    with pytest.raises(ValueError, match="column vector of length 4"):
        lie_derivative(d, sp.Matrix([1, 2]), q)


def test_substitute_curvature_orders():
    e = sp.Derivative(curv, (s, 2)) + 3 * sp.Derivative(curv, s) + curv
    assert substitute_curvature(e) == curv_syms[2] + 3 * curv_syms[1] + curv_syms[0]
    with pytest.raises(ValueError, match="order > 3"):
        substitute_curvature(sp.Derivative(curv, (s, 4)))


def test_structural_zeros(bs_tan):
    L = bs_tan.lie
    for name in ("Lg2z2", "Lg3z2", "Lg2Lg1z2", "Lg2Lg1^2z2"):
        assert sp.simplify(L[name]) == 0, name


def test_Lg2Lg3Lg1z2_has_no_zero_in_domain(bs_tan):
    """L_g2 L_g3 L_g1 z2 = h'(d) (1 - curv d)^2 sec^3(theta) sec^2(beta) > 0 in the domain."""
    hp = sp.diff(bs_tan.z2, d)
    closed = hp * (1 - curv * d) ** 2 / (sp.cos(theta) ** 3 * sp.cos(beta) ** 2)
    assert sp.simplify(bs_tan.lie["Lg2Lg3Lg1z2"] - closed) == 0
    # Each factor is positive inside |d| < R, |theta|, |beta| < pi/2, 1 - curv d > 0;
    # h'(d) = sec^2(pi d / 2R) >= 1. Checked numerically up to the boundary too.
    f = sp.lambdify((d, theta, beta, curv_syms[0], R), substitute_curvature(closed), "numpy")
    rng = np.random.default_rng(2)
    Rv = rng.uniform(0.5, 20, 20000)
    dv = rng.uniform(-0.999999, 0.999999, Rv.size) * Rv
    kv = rng.uniform(-1, 1, Rv.size) / Rv * 0.999
    vals = f(dv, rng.uniform(-1.5707, 1.5707, Rv.size), rng.uniform(-1.5707, 1.5707, Rv.size),
             kv, Rv)
    assert np.all(vals > 0)
    # h'(d) >= 1 for the tan choice: the "strictly larger than a positive number" of Step 1.
    assert sp.simplify(hp - 1 / sp.cos(sp.pi * d / (2 * R)) ** 2) == 0


def test_alpha3_is_minus_k2_z2(bs_tan):
    from derive.config import k2

    assert sp.simplify(bs_tan.alpha3 + k2 * bs_tan.z2) == 0


def test_pi_coefficient_is_Lg3Lg1z2(bs_tan):
    """d z4 / d bhat = L_g3 L_g1 z2: the coefficient of bhat_dot that Pi must dominate."""
    assert sp.simplify(bs_tan.z4_bhat_coeff - bs_tan.lie["Lg3Lg1z2"]) == 0
