"""Step 4 of the design (Section III): the torque law (13) and update laws (10), (14).

One torque law with four run-time extensions beyond the paper, each inert at its
"paper" value, so the paper's law is one point of the same generated function:

* sampled-data boundary layer (``kappa_ts``, ``Ts``, ``m_min``, ``Is_min``): the
  robust term's width per channel is delta2_eff,i = max(delta2, kappa_ts chi^2 Ts / J_lo,i),
  so the robust gain chi^2/delta2_eff never exceeds J_lo/(kappa_ts Ts), what one
  sample can resolve (Ts = 0 or kappa_ts = 0: the paper's Delta);
* nonlinear damping (``k_b``): -k_b (b_u - b_l)^2 (L_g3 V4)^2 u~1 in the first
  channel dominates R_b = (b - bhat) u~1 L_g3 V4, the term (15) leaves uncovered
  (k_b = 0: the paper's law);
* per-channel torque limits (``tau_max1``, ``tau_max2``; 1e30: none) with the
  update laws held while a channel is limited (conditional adaptation);
* offset compensation (``gamma_w1``, ``gamma_w2``, ``w_max1``, ``w_max2``): estimates
  what = (what1, what2) of a constant part w0 of the unknown dynamics
  M1 eta_dot + C1 eta + G1 in each velocity channel, added inside B1_hat^-1 [...] of
  (13), adapted by the update law that cancels their cross term in dV5/dt, projected
  onto |what_i| <= w_max_i, and the robust gain chi raised by sup ||w0|| over that box
  so that Delta dominates (M1 eta_dot + C1 eta + G1) - w0 (gamma_w = w_max = 0: the
  paper's law; docs/offset-free-law.md); at Ts > 0 their gains are capped so that
  one sample resolves the integrator (``sampled_offset_rate``).

The update laws are emitted in the sliding (Filippov) form of the projection:
the estimate stays on a bound while the unprojected rate points outward.

All of it stays symbolic except the time derivative of alpha_5 that chi needs:
that one is obtained by automatic differentiation in ``derive.controller``
(``sympy.diff`` of alpha_5 grows past gigabytes, see shared/NOTES.md). It enters
here through the placeholder symbols ``eta_dot_bound`` and ``psi_dot_bound``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import sympy as sp

from derive.backstepping import Backstepping, bhat, solve_linear, v1r
from derive.config import (
    BoundFunctions,
    Is_min,
    Ts,
    b0,
    c0,
    delta1,
    delta2,
    gamma2,
    gamma_w1,
    gamma_w2,
    k2,
    k3,
    k4,
    k_b,
    kappa_ts,
    kp11,
    kp12,
    kp22,
    l_max,
    l_min,
    lambda_paper,
    m_min,
    r_max,
    r_min,
    tau_max1,
    tau_max2,
    tau_plausible,
    v1,
    v2,
    w_max1,
    w_max2,
)
from derive.model import beta, curv, d, lie_derivative, theta

chat = sp.Symbol("chat", real=True)
v1r_dot = sp.Symbol("v1r_dot", real=True)
#: Upper bound of ||eta_dot|| over the unknown b in [b_l, b_u] (computed by AD).
eta_dot_bound = sp.Symbol("eta_dot_bound", nonnegative=True)
#: Upper bound of ||Psi_dot|| over the unknown b in [b_l, b_u] (computed by AD).
psi_dot_bound = sp.Symbol("psi_dot_bound", nonnegative=True)

#: The unprojected rate of (14), a placeholder in the projection's conditions: its
#: expression holds the limited torque (a Piecewise), and SymPy folds a Piecewise
#: inside a condition, which on this expression takes minutes. The converter binds
#: it to ``TorqueLaw.chat_rate_full_expr``.
chat_rate_full = sp.Symbol("chat_rate_full", real=True)

b_l, b_u = 1 / l_max, 1 / l_min
c_l, c_u = 1 / r_max, 1 / r_min

#: Estimates of the constant part w0 of the unknown dynamics, per velocity channel
#: (u-coordinates, the units of M1 u~_dot: channel 1 a force scaled by Psi11, channel 2
#: a steering torque), and their adaptation gains and known bounds |w0_i| <= w_max_i.
what1, what2 = sp.symbols("what1 what2", real=True)
what = sp.Matrix([what1, what2])
gamma_w = sp.Matrix([gamma_w1, gamma_w2])
w_max = sp.Matrix([w_max1, w_max2])
#: What the design of the offset update law solves for (free symbols while it is derived).
_w_tilde = sp.symbols("w_tilde1 w_tilde2", real=True)
_what_dot = sp.symbols("what_dot1 what_dot2", real=True)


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
    #: The robust gain of Delta: the paper's chi plus ``offset_bound``.
    chi: sp.Expr
    #: The paper's chi: the bound of ||M1 eta_dot + C1 eta + G1|| (assumption 2).
    chi_paper: sp.Expr
    #: sup ||w0|| over the box |w0_i| <= w_max_i (zero without offset compensation).
    offset_bound: sp.Expr
    #: Inertia lower bounds of the two channels in u-coordinates (M1 = Psi' M Psi).
    J_lo: sp.Matrix
    #: Boundary-layer widths of the robust term per channel (delta2 at Ts = 0).
    delta2_eff: sp.Matrix
    Delta: sp.Matrix
    #: L_g3 V4: the coefficient of (b - bhat) u~1 in dV5/dt that (15) leaves uncovered.
    Lg3V4: sp.Expr
    #: Nonlinear damping of R_b in the first channel (zero at k_b = 0).
    damping_b: sp.Expr
    #: Torque demanded by (13) before the limits, and the applied (limited) torque.
    tau_raw: sp.Matrix
    tau: sp.Matrix
    limited: sp.Matrix
    implausible: sp.Expr
    #: 1 while any channel is limited: the update laws are held.
    hold: sp.Expr
    #: The update laws as printed, (10) and (14): they feed the bound chi needs.
    bhat_dot_printed: sp.Expr
    bhat_dot: sp.Expr
    bhat_cut: sp.Expr
    chat_dot: sp.Expr
    chat_cut: sp.Expr
    xi_c: sp.Expr
    #: The expression that ``chat_rate_full`` in ``chat_dot`` and ``chat_cut`` stands for.
    chat_rate_full_expr: sp.Expr
    V4_known: sp.Expr
    #: The offset estimates' update law: unprojected (derived), projected, and cut flags.
    what_rate_full: sp.Matrix
    what_dot: sp.Matrix
    what_cut: sp.Matrix

    @property
    def placeholders(self) -> dict[sp.Symbol, sp.Expr]:
        """Symbols of the law's expressions that stand for a sub-expression."""
        return {chat_rate_full: self.chat_rate_full_expr}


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


def sliding_projection_update(estimate: sp.Expr, full: sp.Expr, lo: sp.Expr, hi: sp.Expr,
                              hold: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """The Filippov (sliding) solution of the projection (10)/(14), and a hold.

    As printed, (10) keeps the leakage on a bound while cutting the drive: at
    bhat = b_u with zeta2 > 0 the rate -delta1 (b_u - b0) points inward, just
    inside the full rate zeta2 - delta1 (bhat - b0) may point outward, and the
    solution slides along the bound. Its Filippov solution is rate = 0 while the
    unprojected rate points outward at (or beyond) a bound, the unprojected rate
    otherwise; the two laws differ only on the bound itself, a set of measure
    zero for the interior solution. This form has no switching on a bound, which
    is what a stiff (implicit) integrator needs, and it is what fixed-step RK4
    with a clamp converges to.

    ``full`` is the unprojected rate ``gain drive - leak (estimate - center)``;
    ``hold`` = 1 sets the rate to zero (conditional adaptation while a torque is
    limited). Returns (rate, cut) where cut = 1 on a bound with the rate held there.
    """
    # evaluate=False throughout: SymPy would query the sign of the huge rate.
    cut = sp.Piecewise(
        (1, sp.And(sp.Le(estimate, lo), sp.Lt(full, 0, evaluate=False), evaluate=False)),
        (1, sp.And(sp.Ge(estimate, hi), sp.Gt(full, 0, evaluate=False), evaluate=False)),
        (0, True), evaluate=False,
    )
    return (1 - hold) * (1 - cut) * full, cut


def update_law_bhat(bs: Backstepping) -> tuple[sp.Expr, sp.Expr]:
    """Update law (10) of bhat: zeta2 - delta1 (bhat - b0), projected onto [b_l, b_u]."""
    return projection_update(bhat, bs.zeta2, 1, delta1, b0, b_l, b_u)


def inertia_lower_bounds(Psi11: sp.Expr, chat: sp.Expr) -> sp.Matrix:
    """Lower bounds of each channel's inertia as the sampled robust term sees it.

    What limits one sample of channel i is its effective inertia divided by the
    unknown part of its input gain.  Effective inertia: u~_dot = M1^-1 (...), so
    channel i responds to its own force through (M1^-1)_ii = 1/J_i with J_i the
    Schur complement of M1 = Psi' M Psi (the inertia with the other channel free).
    For the car of docs/plant.md (M11 = m + (I + I_s) t^2/l^2, M12 = I_s t/l,
    M22 = I_s, t = tan(beta)):

        J_1 = Psi11^2 (m + I t^2/l^2) >= Psi11^2 m_min,
        J_2 = I_s (m + I t^2/l^2) / (m + (I + I_s) t^2/l^2) >= I_s I / (I + I_s),

    so Is_min must bound I_s I/(I + I_s) (0.91 I_s for I >= 0.5, I_s = 0.05; the
    default 0.025 does).  Input gain: (13) inverts B1_hat, so channel 1 receives
    (c/chat) times the force the law asks for, c = 1/r unknown in [c_l, c_u]
    (channel 2's gain is 1, known).  The bound of channel 1 is therefore
    J_1 chat / c >= Psi11^2 m_min chat / c_u: without the factor chat/c_u
    (up to 1/3 for r in [0.2, 0.6]) a small wheel with a light body overshoots
    every sample and, with a one-sample computation delay, limit-cycles
    (docs/sampled-data.md).
    """
    return sp.Matrix([Psi11**2 * m_min * chat / c_u, Is_min])


def robust_term(chi: sp.Expr, u_tilde: sp.Matrix, J_lo: sp.Matrix
                ) -> tuple[sp.Matrix, sp.Matrix]:
    """Robust term Delta of (13), with a sampled-data boundary layer per channel.

    Delta_i = -chi^2 u~_i / (chi ||u~|| + delta2_eff,i) with
    delta2_eff,i = max(delta2, kappa_ts chi^2 Ts / J_lo,i).

    Per sample: inside its layer Delta is a gain g_i = chi^2 / (chi ||u~|| + delta2_eff,i)
    <= J_lo,i / (kappa_ts Ts) on u~_i.  By (12) a torque held over Ts moves u~ by
    -Ts M1^-1 D G u~ (D = B1 B1_hat^-1 = diag(c/chat, 1), G = diag(g_i), the slow terms
    frozen), so channel i contracts by 1 - Ts D_ii g_i / J_i with J_i = 1/(M1^-1)_ii;
    with J_lo,i <= J_i / D_ii (``inertia_lower_bounds``) that factor is in
    [1 - 1/kappa_ts, 1]: a zero-order-hold loop cannot overshoot (kappa_ts = 2: at
    most half the error per sample).  Coupled, the eigenvalues of Ts M1^-1 D G are
    real, positive and at most its trace, <= 2/kappa_ts = 1.  With a one-sample
    computation delay the channel obeys u~_{k+1} = u~_k - a u~_{k-1}, stable for
    a < 1 (|z| = sqrt(a) <= 0.71 at a <= 1/2).  The Kp term adds kp_ii to g_i:
    it needs kp_ii <= (1 - 1/kappa_ts) J_lo,i / Ts on its own (kp22 = 1 holds to
    Ts = 12.5 ms with Is_min = 0.025).

    What it does to (15): u~' Delta <= -chi^2 ||u~||^2 / (chi ||u~|| + dbar) with
    dbar = max_i delta2_eff,i, so u~' (Delta - w) <= dbar for ||w|| <= chi: the
    budget delta2 of (15) becomes dbar, mu2 of (16) gains dbar - delta2 <=
    kappa_ts chi^2 Ts / min_i J_lo,i, and the ultimate bound mu2 / mu1 grows
    linearly with Ts (docs/sampled-data.md).  Ts = 0 or kappa_ts = 0 give
    max(delta2, 0) = delta2 exactly: the paper's Delta.
    """
    ut_norm = sp.sqrt(u_tilde[0] ** 2 + u_tilde[1] ** 2)
    widths = sp.Matrix([sp.Max(delta2, kappa_ts * chi**2 * Ts / J_lo[i], evaluate=False)
                        for i in range(2)])
    Delta = sp.Matrix([-chi**2 * u_tilde[i] / (chi * ut_norm + widths[i]) for i in range(2)])
    return Delta, widths


def damping_R_b(Lg3V4: sp.Expr, ut1: sp.Expr) -> sp.Expr:
    """Nonlinear damping that dominates R_b = (b - bhat) u~1 L_g3 V4 for every state.

    The projection keeps bhat in [b_l, b_u] and b lies there too, so
    |b - bhat| <= b_u - b_l. With x = u~1 L_g3 V4 (b_u - b_l), Young's inequality
    gives |R_b| <= |x| <= k_b x^2 + 1/(4 k_b); adding -k_b (b_u - b_l)^2 (L_g3 V4)^2 u~1
    to the first channel of (13) contributes -k_b x^2 to dV5/dt, so
    R_b - k_b x^2 <= 1/(4 k_b): (15) holds with 1/(4 k_b) added to its constant.
    """
    return -k_b * (b_u - b_l) ** 2 * Lg3V4**2 * ut1


def offset_norm_bound(lo: sp.Matrix, hi: sp.Matrix) -> sp.Expr:
    """sup ||w0|| over the box lo <= w0 <= hi: what the robust term must add to chi.

    The norm is convex, so its maximum over a box is attained at a vertex; the
    vertices are enumerated (for the symmetric box |w0_i| <= w_max_i every vertex
    gives sqrt(w_max1^2 + w_max2^2)).
    """
    norms = [sp.sqrt(sum(x**2 for x in vertex))
             for vertex in itertools.product(*zip(lo, hi, strict=True))]
    return sp.Max(*norms)


def offset_cross_term(u_tilde: sp.Matrix, bracket: sp.Matrix) -> sp.Expr:
    """The (what - w0) terms of dV5/dt, with the update rates still free.

    (13) gives M1 du~/dt = bracket + (B1 - B1_hat) tau - C1 u~ - (M1 eta_dot + C1 eta
    + G1), bracket = B1_hat tau; (B1 - B1_hat) tau is (14)'s. Writing the unknown
    dynamics as w0 + ((M1 eta_dot + C1 eta + G1) - w0) and what = w0 + w_tilde, the
    what-part of u~' bracket is u~' (d bracket / d what) what, whose w_tilde terms are
    u~' (d bracket / d what) w_tilde; V5's added sum_i w_tilde_i^2 / (2 gamma_w,i)
    contributes sum_i w_tilde_i what_dot_i / gamma_w,i. Returned: the sum of the
    terms in w_tilde (only the derivative of the bracket in what is formed: the
    rest of (13) is thousands of operations and takes no part).
    """
    force = (u_tilde.T * bracket)[0]
    in_w = sum(sp.diff(force, w) * t for w, t in zip(what, _w_tilde, strict=True))
    return in_w + sum(t * r / g for t, r, g in zip(_w_tilde, _what_dot, gamma_w, strict=True))


def update_law_offset(u_tilde: sp.Matrix, bracket: sp.Matrix) -> sp.Matrix:
    """Unprojected update law of what, Step 4: zero every (what_i - w0_i) term of dV5/dt.

    Solved, not typed: the coefficient of w_tilde_i in :func:`offset_cross_term` is
    linear in what_dot_i; its root is what_dot_i = -gamma_w,i u~_i (checked in
    tests/test_offset_free.py). The bracket must be affine in what with the identity
    as coefficient (what enters (13) as B1_hat^-1 what).
    """
    cross = offset_cross_term(u_tilde, bracket)
    rates = []
    for t, r in zip(_w_tilde, _what_dot, strict=True):
        coeff = sp.diff(cross, t)
        if any(x in coeff.free_symbols for x in _w_tilde):
            raise ValueError("the offset cross term is not linear in the estimation error")
        rates.append(solve_linear(coeff, r))
    return sp.Matrix(rates)


def sampled_offset_rate(rate: sp.Expr, gamma: sp.Expr, gain: sp.Expr) -> sp.Expr:
    """The offset estimate's rate at a sample period Ts: the integrator kept resolvable.

    Per channel, near the path (12) and the update law with the torque held over Ts
    and the slow terms frozen are u~_{k+1} = u~_k + (Ts/J)(-g u~_k + e_k),
    e_{k+1} = e_k - Ts gamma u~_k (e = what - w0, g the channel's gain on u~: kp_ii
    plus the robust term's chi^2/(chi ||u~|| + delta2_eff,i), J its inertia). With
    a = g Ts/J and c = gamma Ts^2/J the characteristic polynomial is
    z^2 - (2 - a) z + 1 - a + c, inside the unit circle (Jury) for 0 < c < a <= 1:
    gamma Ts < g, independent of J. The gain actually used is

        gamma_eff = gamma / (1 + kappa_ts gamma Ts / g)  <  g / (kappa_ts Ts),

    so c < a / kappa_ts; Ts = 0 or kappa_ts = 0 give gamma exactly (the continuous
    law and its proof). With gamma Ts > g the frozen channel is unstable: the
    variant's gamma_w = 5000 exceeds g/Ts at 10 ms (g ~ J_lo/(kappa_ts Ts) in the
    sampled layer). ``rate`` is the derived rate -gamma u~_i; returned:
    rate gamma_eff/gamma.
    """
    return rate / (1 + kappa_ts * gamma * Ts / gain)


def torque_limit(tau_raw: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix]:
    """Per-channel limits |tau_i| <= tau_max_i; returns (applied torque, limited flags).

    Comparisons, not min/max: a NaN demand stays NaN (fmin/fmax would return the
    limit and hide it from the guard), and on a microcontroller two compares are
    cheaper than the libm calls.
    """
    limits = (tau_max1, tau_max2)
    limited = sp.Matrix([sp.Piecewise((1, _exceeds(tau_raw[i], limits[i])), (0, True),
                                      evaluate=False) for i in range(2)])
    # if |x| > L then sign(x) L else x (a clamp written with min/max is what CasADi
    # would otherwise reduce it to).
    tau = sp.Matrix([sp.Piecewise((sp.sign(tau_raw[i], evaluate=False) * limits[i],
                                   _exceeds(tau_raw[i], limits[i])),
                                  (tau_raw[i], True), evaluate=False) for i in range(2)])
    return tau, limited


def _exceeds(x: sp.Expr, limit: sp.Expr) -> sp.Basic:
    """|x| > limit, unevaluated (SymPy would otherwise query the sign of a huge x)."""
    return sp.Gt(sp.Abs(x, evaluate=False), limit, evaluate=False)


def derive_torque_law(bs: Backstepping, bounds: BoundFunctions, *, damping: bool = True,
                      offset: bool = True) -> TorqueLaw:
    """Torque law (13), Lambda, chi, Delta, the update law (14) of chat and that of what.

    ``damping=False`` leaves the R_b damping out of the derivation altogether (k_b
    then has no effect), ``offset=False`` the offset compensation (what, its update
    law and the growth of chi; gamma_w, w_max then have no effect and what stays at
    its input): only to measure what each costs in operations.
    """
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
    chi_paper = (bounds.f_M * Psi_norm**2 * eta_dot_bound + bounds.f_G * Psi_norm
                 + (bounds.f_C + bounds.f_M * psi_dot_bound) * Psi_norm**2 * eta_norm)
    # With what in (13) the robust term must dominate (M1 eta_dot + C1 eta + G1) - w0,
    # whose norm is at most chi_paper + sup ||w0|| over the projection box.
    offset_bound = offset_norm_bound(-w_max, w_max) if offset else sp.Integer(0)
    chi = chi_paper + offset_bound
    J_lo = inertia_lower_bounds(Psi11, chat)
    Delta, delta2_eff = robust_term(chi, u_tilde, J_lo)
    damping_b = damping_R_b(Lg3V4, u_tilde[0]) if damping else sp.Integer(0)
    Kp = sp.Matrix([[kp11, kp12], [kp12, kp22]])
    bracket = -Kp * u_tilde + Delta + Lambda + sp.Matrix([damping_b, 0])
    if offset:
        bracket = bracket + what
    tau_raw = B1_hat.inv() * bracket
    tau, limited = torque_limit(tau_raw)
    implausible = sp.Piecewise(
        (1, sp.Or(_exceeds(tau_raw[0], tau_plausible), _exceeds(tau_raw[1], tau_plausible),
                  evaluate=False)),
        (0, True), evaluate=False)
    hold = sp.Max(limited[0], limited[1], evaluate=False)

    # (10) as printed feeds chi's bound of d(alpha5)/dt (so the torques are those of
    # the paper's law); the estimates themselves move by its sliding form.
    bhat_dot_printed, _ = update_law_bhat(bs)
    bhat_dot, bhat_cut = sliding_projection_update(bhat, bs.zeta2 - delta1 * (bhat - b0),
                                                   b_l, b_u, hold)
    # (14) with the applied torque: the cross term of dV5/dt is u~' (B1 - B1_hat) tau
    # for the torque the robot receives.
    xi_c = u_tilde[0] * tau[0] * one_minus / (sp.cos(theta) * sp.cos(beta))
    chat_full = gamma2 * xi_c - delta1 * (chat - c0)
    chat_dot, chat_cut = sliding_projection_update(chat, chat_rate_full, c_l, c_u, hold)
    # The offset estimates: the derived rate, projected onto |what_i| <= w_max_i and
    # held with the others while a torque is limited (no integrator wind-up).
    if offset:
        # The derived rate, and the gain it holds at Ts > 0 (sampled_offset_rate).
        ut_norm = sp.sqrt(u_tilde[0] ** 2 + u_tilde[1] ** 2)
        gains = [Kp[i, i] + chi**2 / (chi * ut_norm + delta2_eff[i]) for i in range(2)]
        what_full = sp.Matrix([sampled_offset_rate(r, gamma_w[i], gains[i])
                               for i, r in enumerate(update_law_offset(u_tilde, bracket))])
        proj = [sliding_projection_update(what[i], what_full[i], -w_max[i], w_max[i], hold)
                for i in range(2)]
        what_dot = sp.Matrix([r for r, _ in proj])
        what_cut = sp.Matrix([c for _, c in proj])
    else:
        what_full = what_dot = what_cut = sp.zeros(2, 1)
    return TorqueLaw(
        u1=u1, u_tilde=u_tilde, Psi11=Psi11, Psi_norm=Psi_norm, B1=B1, B1_hat=B1_hat,
        Lambda_derived=Lambda_derived, Lambda_paper=Lambda_paper, Lambda=Lambda,
        eta_norm=eta_norm, chi=chi, chi_paper=chi_paper, offset_bound=offset_bound,
        J_lo=J_lo, delta2_eff=delta2_eff, Delta=Delta,
        Lg3V4=Lg3V4, damping_b=damping_b, tau_raw=tau_raw, tau=tau, limited=limited,
        implausible=implausible, hold=hold, bhat_dot_printed=bhat_dot_printed,
        bhat_dot=bhat_dot, bhat_cut=bhat_cut, chat_dot=chat_dot, chat_cut=chat_cut,
        xi_c=xi_c, chat_rate_full_expr=chat_full, V4_known=V4,
        what_rate_full=what_full, what_dot=what_dot, what_cut=what_cut,
    )
