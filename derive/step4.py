"""Step 4 of the design (Section III): the torque law (13) and update laws (10), (14).

All of it stays symbolic except the time derivative of alpha_5 that chi needs:
that one is obtained by automatic differentiation in ``derive.controller``
(``sympy.diff`` of alpha_5 grows past gigabytes, see shared/NOTES.md). It enters
here through the placeholder symbols ``eta_dot_bound`` and ``psi_dot_bound``.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derive.backstepping import Backstepping, bhat, v1r
from derive.config import (
    BoundFunctions,
    b0,
    c0,
    delta1,
    delta2,
    gamma2,
    k2,
    k3,
    k4,
    kp11,
    kp12,
    kp22,
    l_max,
    l_min,
    lambda_paper,
    r_max,
    r_min,
    v1,
    v2,
)
from derive.model import beta, curv, d, lie_derivative, theta

chat = sp.Symbol("chat", real=True)
v1r_dot = sp.Symbol("v1r_dot", real=True)
#: Upper bound of ||eta_dot|| over the unknown b in [b_l, b_u] (computed by AD).
eta_dot_bound = sp.Symbol("eta_dot_bound", nonnegative=True)
#: Upper bound of ||Psi_dot|| over the unknown b in [b_l, b_u] (computed by AD).
psi_dot_bound = sp.Symbol("psi_dot_bound", nonnegative=True)

b_l, b_u = 1 / l_max, 1 / l_min
c_l, c_u = 1 / r_max, 1 / r_min


@dataclass(frozen=True)
class TorqueLaw:
    """The objects of Step 4 as SymPy expressions."""

    u1: sp.Expr
    u_tilde: sp.Matrix
    Psi11: sp.Expr
    Psi_norm: sp.Expr
    B1: sp.Matrix
    B1_hat: sp.Matrix
    Lambda_derived: sp.Matrix
    Lambda_paper: sp.Matrix
    Lambda: sp.Matrix
    eta_norm: sp.Expr
    chi: sp.Expr
    Delta: sp.Matrix
    tau: sp.Matrix
    bhat_dot: sp.Expr
    bhat_cut: sp.Expr
    chat_dot: sp.Expr
    chat_cut: sp.Expr
    xi_c: sp.Expr
    V4_known: sp.Expr


def projection_update(estimate: sp.Expr, drive: sp.Expr, gain_drive: sp.Expr,
                      leak: sp.Expr, center: sp.Expr, lo: sp.Expr, hi: sp.Expr
                      ) -> tuple[sp.Expr, sp.Expr]:
    """Modified projection of (10)/(14): ``gain*drive - leak*(est - center)``, with the
    drive switched off at a bound when it points outward.

    Returns (rate, cut) where cut is 1 when the drive is switched off. The leakage
    term always points into [lo, hi] at the bounds since center is inside.
    """
    cut = sp.Piecewise(
        (1, sp.And(estimate <= lo, drive < 0)),
        (1, sp.And(estimate >= hi, drive > 0)),
        (0, True),
    )
    rate = (1 - cut) * gain_drive * drive - leak * (estimate - center)
    return rate, cut


def update_law_bhat(bs: Backstepping) -> tuple[sp.Expr, sp.Expr]:
    """Update law (10) of bhat: zeta2 - delta1 (bhat - b0), projected onto [b_l, b_u]."""
    return projection_update(bhat, bs.zeta2, 1, delta1, b0, b_l, b_u)


def derive_torque_law(bs: Backstepping, bounds: BoundFunctions) -> TorqueLaw:
    """Torque law (13), Lambda, chi, Delta and the update law (14) of chat."""
    one_minus = 1 - curv * d
    u1 = v1 * sp.cos(theta) / one_minus
    u_tilde = sp.Matrix([u1 - v1r, v2 - bs.alpha5])
    Psi11 = one_minus / sp.cos(theta)
    Psi_norm = sp.Max(sp.Abs(Psi11), 1)  # spectral norm of diag[Psi11, 1]
    c = sp.Symbol("c", positive=True)
    B1 = sp.diag(c * one_minus / (sp.cos(theta) * sp.cos(beta)), 1)
    B1_hat = B1.subs(c, chat)

    # Lambda cancels the u_tilde cross terms of dV4/dt: with u1 = v1* + ut1 and
    # u2 = alpha5 + ut2, dV4/dt gains ut1 (L_g1 + b L_g3) V4 + ut2 L_g2 V4.
    # The unknown b is replaced by bhat; the (b - bhat) ut1 remainder is what the
    # Lyapunov audit reports.
    f = bs.fields
    V4 = (bs.z2**2 + bs.z3**2 + bs.z4**2) / 2
    # V4 depends on s through curv(s); the Lie derivative's chain rule brings curv'.
    Lg1V4 = lie_derivative(V4, f.g1)
    Lg3V4 = lie_derivative(V4, f.g3)
    Lg2V4 = lie_derivative(V4, f.g2)
    Lambda_derived = sp.Matrix([-(Lg1V4 + bhat * Lg3V4), -Lg2V4])
    Lambda_paper = sp.Matrix([k2 * bs.z2**2 + k3 * bs.z3**2 + k4 * bs.z4**2,
                              -bs.z4 * bhat * bs.lie["Lg2Lg3Lg1z2"]])
    Lambda = sp.Matrix([
        lambda_paper * Lambda_paper[0] + (1 - lambda_paper) * Lambda_derived[0],
        Lambda_derived[1],
    ])

    eta_norm = sp.sqrt(v1r**2 + bs.alpha5**2)
    chi = (bounds.f_M * Psi_norm**2 * eta_dot_bound + bounds.f_G * Psi_norm
           + (bounds.f_C + bounds.f_M * psi_dot_bound) * Psi_norm**2 * eta_norm)
    ut_norm = sp.sqrt(u_tilde[0] ** 2 + u_tilde[1] ** 2)
    Delta = -chi**2 * u_tilde / (chi * ut_norm + delta2)
    Kp = sp.Matrix([[kp11, kp12], [kp12, kp22]])
    tau = B1_hat.inv() * (-Kp * u_tilde + Delta + Lambda)

    bhat_dot, bhat_cut = update_law_bhat(bs)
    xi_c = u_tilde[0] * tau[0] * one_minus / (sp.cos(theta) * sp.cos(beta))
    chat_dot, chat_cut = projection_update(chat, xi_c, gamma2, delta1, c0, c_l, c_u)
    return TorqueLaw(
        u1=u1, u_tilde=u_tilde, Psi11=Psi11, Psi_norm=Psi_norm, B1=B1, B1_hat=B1_hat,
        Lambda_derived=Lambda_derived, Lambda_paper=Lambda_paper, Lambda=Lambda,
        eta_norm=eta_norm, chi=chi, Delta=Delta, tau=tau, bhat_dot=bhat_dot,
        bhat_cut=bhat_cut, chat_dot=chat_dot, chat_cut=chat_cut, xi_c=xi_c, V4_known=V4,
    )
