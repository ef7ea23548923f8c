"""The paper's printed expanded formulas, transcribed for cross-checking only.

Nothing in the generated controller comes from here. Each function types in a
formula exactly as printed in Section III, in terms of the Lie-derivative table
of the derivation, so that ``tests/test_derive_paper.py`` and the derivation
report can say which printed formulas agree with the derivation and which do not.
"""

from __future__ import annotations

import sympy as sp

from derive.backstepping import Backstepping, b_true, bhat, bhat_dot, v1r
from derive.config import b0, delta1, delta2, gamma1, k2, k3, k4


def printed_dz3(bs: Backstepping) -> sp.Expr:
    """Eq. (8): dz3/dt = v1* L_g1^2 z2 - k2^2 z2 v1* + k2 z3 v1* + b v1* L_g3 L_g1 z2."""
    L = bs.lie
    return (v1r * L["Lg1^2z2"] - k2**2 * bs.z2 * v1r + k2 * bs.z3 * v1r
            + b_true * v1r * L["Lg3Lg1z2"])


def printed_dz4(bs: Backstepping, u2: sp.Expr) -> sp.Expr:
    """The expression for dz4/dt at the end of Step 2, as printed."""
    L, z2, z3, z4, b = bs.lie, bs.z2, bs.z3, bs.z4, b_true
    return (v1r * L["Lg1^3z2"] + (k2 + k3) * z4 * v1r
            - (k2 * k3 + k2**2 - 1 + k2**2) * z3 * v1r
            - (2 * k2 - k2**3 + k3) * z2 * v1r + bhat_dot * L["Lg3Lg1z2"]
            + bhat * v1r * L["Lg1Lg3Lg1z2"] + (k2 + k3) * (b - bhat) * v1r * L["Lg3Lg1z2"]
            + bhat * b * v1r * L["Lg3^2Lg1z2"] + b * v1r * L["Lg3Lg1^2z2"]
            + bhat * u2 * L["Lg2Lg3Lg1z2"])


def printed_alpha5(bs: Backstepping) -> sp.Expr:
    """alpha_5 of Step 3, as printed (with the derivation's Pi, which matches the print)."""
    L, z2, z3, z4 = bs.lie, bs.z2, bs.z3, bs.z4
    num = (-k4 * z4 * v1r - z3 * v1r - v1r * L["Lg1^3z2"] - (k2 + k3) * z4 * v1r
           + (k2 * k3 + k2**2 - 1 + k2**2) * z3 * v1r + (2 * k2 - k2**3 + k3) * z2 * v1r
           + bs.Pi - bhat * v1r * L["Lg1Lg3Lg1z2"] - bhat**2 * v1r * L["Lg3^2Lg1z2"]
           - bhat * v1r * L["Lg3Lg1^2z2"])
    return num / (bhat * L["Lg2Lg3Lg1z2"])


def printed_alpha4(bs: Backstepping) -> sp.Expr:
    """Eq. (9): alpha_4 = -(k2 + k3) z3 - (1 - k2^2) z2 - bhat L_g3 L_g1 z2."""
    return -(k2 + k3) * bs.z3 - (1 - k2**2) * bs.z2 - bhat * bs.lie["Lg3Lg1z2"]


def printed_zeta2(bs: Backstepping) -> sp.Expr:
    """zeta_2 of Step 3, as printed."""
    L = bs.lie
    return bs.zeta1 + bs.z4 * v1r * gamma1 * (
        (k2 + k3) * L["Lg3Lg1z2"] + bhat * L["Lg3^2Lg1z2"] + L["Lg3Lg1^2z2"])


def printed_Pi(bs: Backstepping) -> sp.Expr:
    """Pi of Step 3, as printed."""
    L = bs.lie["Lg3Lg1z2"]
    w = sp.sqrt(1 + bs.zeta2**2) + delta1 * sp.sqrt(1 + (bhat - b0) ** 2)
    return -w * L * sp.tanh(bs.z4 * w * L / delta2)

