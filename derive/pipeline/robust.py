"""The channel-wise pieces of Step 4 that do not depend on the vehicle.

The projections of the update laws (10)/(14), the robust term Delta of (13) with
its sampled-data boundary layer, and the torque limits: the same expressions as
``derive/step4.py`` (whose docstrings give the proofs), written for any vehicle.
Phase B of issue 24 makes ``derive/step4.py`` the paper's car's call of the
pipeline and removes its copies (PHASE_B.md).
"""

from __future__ import annotations

import sympy as sp

from derive.pipeline.symbols import Ts, delta2, kappa_ts, tau_max1, tau_max2


def projection_update(estimate: sp.Expr, drive: sp.Expr, gain_drive: sp.Expr,
                      leak: sp.Expr, center: sp.Expr, lo: sp.Expr, hi: sp.Expr
                      ) -> tuple[sp.Expr, sp.Expr]:
    """Modified projection of (10)/(14) as printed: ``gain*drive - leak*(est - center)``
    with the drive switched off at a bound when it points outward; returns (rate, cut)."""
    cut = sp.Piecewise(
        (1, sp.And(estimate <= lo, drive < 0)),
        (1, sp.And(estimate >= hi, drive > 0)),
        (0, True),
    )
    return (1 - cut) * gain_drive * drive - leak * (estimate - center), cut


def sliding_projection_update(estimate: sp.Expr, full: sp.Expr, lo: sp.Expr, hi: sp.Expr,
                              hold: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """The Filippov (sliding) form of the projection: rate 0 on a bound while the
    unprojected rate ``full`` points outward, and 0 while ``hold`` = 1."""
    cut = sp.Piecewise(
        (1, sp.And(sp.Le(estimate, lo), sp.Lt(full, 0, evaluate=False), evaluate=False)),
        (1, sp.And(sp.Ge(estimate, hi), sp.Gt(full, 0, evaluate=False), evaluate=False)),
        (0, True), evaluate=False,
    )
    return (1 - hold) * (1 - cut) * full, cut


def robust_term(chi: sp.Expr, u_tilde: sp.Matrix, J_lo: sp.Matrix
                ) -> tuple[sp.Matrix, sp.Matrix]:
    """Delta_i = -chi^2 u~_i / (chi ||u~|| + delta2_eff,i),
    delta2_eff,i = max(delta2, kappa_ts chi^2 Ts / J_lo,i); returns (Delta, widths)."""
    ut_norm = sp.sqrt(u_tilde[0] ** 2 + u_tilde[1] ** 2)
    widths = sp.Matrix([sp.Max(delta2, kappa_ts * chi**2 * Ts / J_lo[i], evaluate=False)
                        for i in range(2)])
    Delta = sp.Matrix([-chi**2 * u_tilde[i] / (chi * ut_norm + widths[i]) for i in range(2)])
    return Delta, widths


def exceeds(x: sp.Expr, limit: sp.Expr) -> sp.Basic:
    """|x| > limit, unevaluated (SymPy would otherwise query the sign of a huge x)."""
    return sp.Gt(sp.Abs(x, evaluate=False), limit, evaluate=False)


def torque_limit(tau_raw: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix]:
    """Per-channel limits |tau_i| <= tau_max_i; returns (applied torque, limited flags).

    Comparisons, not min/max: a NaN demand stays NaN and reaches the guard.
    """
    limits = (tau_max1, tau_max2)
    limited = sp.Matrix([sp.Piecewise((1, exceeds(tau_raw[i], limits[i])), (0, True),
                                      evaluate=False) for i in range(2)])
    tau = sp.Matrix([sp.Piecewise((sp.sign(tau_raw[i], evaluate=False) * limits[i],
                                   exceeds(tau_raw[i], limits[i])),
                                  (tau_raw[i], True), evaluate=False) for i in range(2)])
    return tau, limited
