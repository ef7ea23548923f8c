"""Cross-check of the derivation against the paper's printed formulas, and the
backstepping identity of Step 3, at seeded random points with 50-digit arithmetic.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import mpmath
import sympy as sp

from derive import paper
from derive.backstepping import Backstepping, b_true, bhat, bhat_dot, v1r
from derive.checks import DPS, mp_function, random_points, rel_diff, u2_free
from derive.config import k2, k3
from derive.model import lie_derivative, q

#: Agreement threshold at 50 digits: anything above it is a real difference.
AGREE = 1e-35


@dataclass(frozen=True)
class Finding:
    """How a printed formula compares with the derived one."""

    name: str
    printed_in: str
    agrees_for_random_gains: bool
    agrees_when_k2_equals_k3: bool
    max_rel_diff_random_gains: float
    max_rel_diff_k2_equals_k3: float
    #: Whether printed - derived equals the stated closed-form difference everywhere.
    difference_explained: bool
    difference: str

    def as_dict(self) -> dict:
        return asdict(self)


def derived_rates(bs: Backstepping) -> dict[str, sp.Expr]:
    """dz3/dt and dz4/dt along (3) with u1 = v1*, true b, u2 and bhat_dot free."""
    f = bs.fields
    u2 = u2_free
    dz3 = (v1r * lie_derivative(bs.z3, f.g1) + b_true * v1r * lie_derivative(bs.z3, f.g3)
           + u2 * lie_derivative(bs.z3, f.g2))
    dz4 = (v1r * lie_derivative(bs.z4, f.g1) + b_true * v1r * lie_derivative(bs.z4, f.g3)
           + u2 * lie_derivative(bs.z4, f.g2) + sp.diff(bs.z4, bhat) * bhat_dot)
    return {"dz3": dz3, "dz4": dz4}


def _compare(name, printed_in, printed, derived, difference, diff_text, n, seed) -> Finding:
    fp, fd = mp_function(printed), mp_function(derived)
    fdiff = mp_function(difference)
    worst = {False: 0.0, True: 0.0}
    explained = True
    with mpmath.workdps(DPS):  # the subtraction itself must be at 50 digits
        for equal_k in (False, True):
            for pt in random_points(seed, n, equal_k=equal_k):
                a, b = fp(pt), fd(pt)
                worst[equal_k] = max(worst[equal_k], rel_diff(a, b))
                explained &= rel_diff(a - b, fdiff(pt)) < AGREE
    return Finding(
        name=name, printed_in=printed_in,
        agrees_for_random_gains=worst[False] < AGREE, agrees_when_k2_equals_k3=worst[True] < AGREE,
        max_rel_diff_random_gains=float(f"{worst[False]:.3g}"),
        max_rel_diff_k2_equals_k3=float(f"{worst[True]:.3g}"),
        difference_explained=bool(explained), difference=diff_text,
    )


def paper_crosscheck(bs: Backstepping, Lambda1_derived: sp.Expr, Lambda1_paper: sp.Expr,
                     n: int = 12, seed: int = 8) -> list[Finding]:
    """Compare each printed formula with the derivation; see docs/derivation-report.md."""
    rates = derived_rates(bs)
    z3, z4 = bs.z3, bs.z4
    L2 = bs.lie["Lg2Lg3Lg1z2"]
    zero = sp.Integer(0)
    return [
        _compare("alpha4", "eq. (9)", paper.printed_alpha4(bs), bs.alpha4, zero, "0", n, seed),
        _compare("dz3/dt", "eq. (8)", paper.printed_dz3(bs), rates["dz3"], zero, "0", n, seed),
        _compare("dz4/dt", "Step 2, expression after the closed loop of z3",
                 paper.printed_dz4(bs, u2_free), rates["dz4"], (k3**2 - k2**2) * z3 * v1r,
                 "(k3^2 - k2^2) z3 v1*: the printed z3 coefficient (k2 k3 + k2^2 - 1 + k2^2) "
                 "should read (k2 k3 + k3^2 - 1 + k2^2)", n, seed),
        _compare("zeta2", "Step 3, after (10)", paper.printed_zeta2(bs), bs.zeta2, zero, "0",
                 n, seed),
        _compare("Pi", "Step 3", paper.printed_Pi(bs), bs.Pi, zero, "0", n, seed),
        _compare("alpha5", "Step 3", paper.printed_alpha5(bs), bs.alpha5,
                 (k2**2 - k3**2) * z3 * v1r / (bhat * L2),
                 "(k2^2 - k3^2) z3 v1* / (bhat L_g2 L_g3 L_g1 z2): the same k2^2 for k3^2 "
                 "misprint as in dz4/dt", n, seed),
        _compare("Lambda1", "Step 4, after (14)", Lambda1_paper, Lambda1_derived,
                 z4 * (bs.Pi - bs.alpha5 * lie_derivative(z4, bs.fields.g2)) / v1r,
                 "z4 (Pi - alpha5 L_g2 z4) / v1*: the printed Lambda_1 assumes every term of "
                 "dV4/dt scales with u1, but the u2-channel terms (Pi and alpha5 L_g2 z4) "
                 "do not", n, seed),
    ]


def dV4_identity(bs: Backstepping, n: int = 10, seed: int = 4) -> float:
    """Max |dV4/dt (chain rule along (3), u1 = v1*, u2 = alpha5) - claimed form|, relative.

    V4 = (z2^2 + z3^2 + z4^2)/2 + (bhat - b)^2/(2 gamma1); the claim is
    -(k2 z2^2 + k3 z3^2 + k4 z4^2) v1* + z4 Pi + z4 L_g3L_g1z2 bhat_dot
    + (bhat - b)(bhat_dot - zeta2)/gamma1, for free b, bhat and bhat_dot.
    """
    from derive.config import gamma1

    V4 = (bs.z2**2 + bs.z3**2 + bs.z4**2) / 2 + (bhat - b_true) ** 2 / (2 * gamma1)
    f = bs.fields
    qdot = (f.g1 + b_true * f.g3) * v1r + f.g2 * u2_free
    grad = [sp.diff(V4, x) for x in q]
    g_fns = [mp_function(g) for g in grad]
    db_fn = mp_function(sp.diff(V4, bhat))
    qdot_fns = [mp_function(e) for e in qdot]
    a5_fn = mp_function(bs.alpha5)
    claim_fn = mp_function(bs.dV4_claimed)
    worst = 0.0
    with mpmath.workdps(DPS):
        for pt in random_points(seed, n):
            pt = dict(pt)
            pt[u2_free] = a5_fn(pt)
            lhs = sum(g(pt) * qd(pt) for g, qd in zip(g_fns, qdot_fns, strict=True)) \
                + db_fn(pt) * mpmath.mpf(pt[bhat_dot])
            worst = max(worst, rel_diff(lhs, claim_fn(pt)))
    return worst
