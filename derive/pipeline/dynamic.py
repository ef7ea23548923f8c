"""Step 4 for any vehicle: the torque law (13) and the update laws (10), (14).

The paper's Step 4 (``derive/step4.py`` for the car, as it is today) written for
the vehicle's own Psi, input matrix and unknowns:

* u = Psi^-1 v, u~ = u - eta with eta = (v1*, alpha_{n+2}) (11);
* (4): M1 u_dot + C1 u + G1 = B1 tau with M1 = Psi' M Psi, B1 = Psi' diag(c) B0, Psi
  diagonal, B0 known (``derive.pipeline.lagrange.known_input_matrix``), c the input
  gains (1 or an unknown :class:`InputGain` per channel: the differential drive has
  two, the car one);
* tau = B1_hat^-1 (-Kp u~ + Delta + Lambda + damping) (13), B1_hat with the estimates;
* Lambda = -[(L_g1 + sum bhat_j L_g3_j) V_n, L_g2 V_n] cancels the u~ cross terms of
  dV_n/dt (the derived Lambda; the paper's printed first entry sum k_i z_i^2 is
  selectable by ``lambda_paper``);
* chi bounds ||M1 eta_dot + C1 eta + G1|| through f_M, f_C, f_G and ||Psi||, ||Psi_dot||,
  ||eta_dot|| (the last two by AD over the drift parameters' box, in
  ``derive.pipeline.assemble``); Delta with the sampled-data boundary layer;
* the R_b damping -k_b sum_j (b_u,j - b_l,j)^2 (L_g3_j V_n)^2 u~1 (Young's inequality
  per drift parameter, as ``derive.step4.damping_R_b``);
* per input gain c_i: xi_i = u~_i Psi_ii (B0 tau)_i, the coefficient of (c_i - chat_i)
  in u~' (B1 - B1_hat) tau, and (14): chat_i_dot = gamma xi_i - delta1 (chat_i - c0_i).

Phase B folds in the features the ``law`` and ``sampled`` branches add to
``derive/step4.py`` meanwhile (PHASE_B.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derive.pipeline.chain import Chain, lie_derivative
from derive.pipeline.lagrange import gain_vector, known_input_matrix
from derive.pipeline.robust import (
    exceeds,
    projection_update,
    robust_term,
    sliding_projection_update,
    torque_limit,
)
from derive.pipeline.symbols import (
    delta1,
    eta_dot_bound,
    k_b,
    kp11,
    kp12,
    kp22,
    lambda_paper,
    psi_dot_bound,
    tau_plausible,
    v1,
    v1r,
    v2,
)
from derive.pipeline.vehicle import DriftParameter, InputGain


@dataclass(frozen=True)
class DynamicLaw:
    """The objects of Step 4 as SymPy expressions."""

    u: sp.Matrix
    u_tilde: sp.Matrix
    Psi: sp.Matrix
    Psi_norm: sp.Expr
    B0: sp.Matrix
    B1: sp.Matrix
    B1_hat: sp.Matrix
    Lambda_derived: sp.Matrix
    Lambda_paper: sp.Matrix
    Lambda: sp.Matrix
    eta_norm: sp.Expr
    chi: sp.Expr
    J_lo: sp.Matrix
    delta2_eff: sp.Matrix
    Delta: sp.Matrix
    #: L_g3_j V_n per drift parameter: the coefficient of (b_j - bhat_j) u~1 in dV/dt.
    LgV: dict[DriftParameter, sp.Expr]
    damping: sp.Expr
    tau_raw: sp.Matrix
    tau: sp.Matrix
    limited: sp.Matrix
    implausible: sp.Expr
    hold: sp.Expr
    #: (10) as printed per drift parameter (it feeds chi's bound of d alpha/dt).
    drift_rates_printed: dict[DriftParameter, sp.Expr]
    drift_rates: dict[DriftParameter, sp.Expr]
    drift_cuts: dict[DriftParameter, sp.Expr]
    xi: dict[InputGain, sp.Expr]
    gain_rates: dict[InputGain, sp.Expr]
    gain_cuts: dict[InputGain, sp.Expr]
    #: The expression each gain's ``rate_full`` placeholder stands for.
    gain_rates_full: dict[InputGain, sp.Expr]
    V_known: sp.Expr

    @property
    def placeholders(self) -> dict[sp.Symbol, sp.Expr]:
        """Symbols of the law's expressions that stand for a sub-expression."""
        return {g.rate_full: e for g, e in self.gain_rates_full.items()}

    @property
    def u1(self) -> sp.Expr:
        return self.u[0]


def inertia_lower_bounds(chain: Chain, Psi: sp.Matrix) -> sp.Matrix:
    """J_lo,i = Psi_ii^2 J_min,i prod(chat/c_u): channel i's inertia over its unknown gain.

    As ``derive.step4.inertia_lower_bounds``: in u-coordinates (M1^-1)_ii =
    (M^-1)_ii / Psi_ii^2 for a diagonal Psi, so the Schur complement J_i of M1 is
    Psi_ii^2 times that of M, bounded below by the vehicle's run-time parameter
    J_min,i; (13) hands channel i (c_i / chat_i) times the force asked for, so the
    sampled robust term must see J_i chat_i / c_i >= J_lo,i.
    """
    veh = chain.vehicle
    out = []
    for i in range(2):
        J = Psi[i, i] ** 2 * veh.dynamics.inertia_lower_bounds[i]
        for g in veh.input_gains:
            if g.channel == i:
                J = J * g.estimate / g.upper
        out.append(J)
    return sp.Matrix(out)


def derive_dynamic_law(chain: Chain, *, damping: bool = True) -> DynamicLaw:
    """Torque law (13), Lambda, chi, Delta and the update laws (10), (14).

    ``damping=False`` leaves the R_b damping out (k_b has no effect then): only to
    measure what the correction costs in operations.
    """
    veh = chain.vehicle
    q, bounds = veh.q, veh.dynamics.bounds
    Psi = sp.diag(*veh.psi)
    u = sp.Matrix([v1 / veh.psi[0], v2 / veh.psi[1]])
    u_tilde = sp.Matrix([u[0] - v1r, u[1] - chain.steering_law])
    Psi_norm = sp.Max(sp.Abs(veh.psi[0]), sp.Abs(veh.psi[1]))  # spectral norm of diag

    B0 = sp.Matrix(known_input_matrix(veh))
    B1 = Psi.T * sp.diag(*gain_vector(veh, plant=False)) * B0
    B1_hat = B1.subs({g.symbol: g.estimate for g in veh.input_gains})

    # With u1 = v1* + u~1, u2 = alpha + u~2, dV_n/dt gains u~1 (L_g1 + sum b L_g3) V_n +
    # u~2 L_g2 V_n; the unknown b_j is replaced by its estimate, the remainder
    # (b_j - bhat_j) u~1 L_g3_j V_n is what the damping dominates.
    V = chain.V()
    Lg1V = lie_derivative(V, veh.drift, q)
    LgV = {p: lie_derivative(V, p.field, q) for p in veh.drift_parameters}
    Lg2V = lie_derivative(V, veh.steer, q)
    Lambda_derived = sp.Matrix([-(Lg1V + sp.Add(*[p.estimate * LgV[p] for p in LgV])),
                                -Lg2V])
    printed = sp.Add(*[k * z**2 for k, z in zip(chain.gains, chain.z, strict=True)])
    Lambda_paper = sp.Matrix([printed, Lambda_derived[1]])
    Lambda = sp.Matrix([lambda_paper * Lambda_paper[0] + (1 - lambda_paper) * Lambda_derived[0],
                        Lambda_derived[1]])

    eta_norm = sp.sqrt(v1r**2 + chain.steering_law**2)
    chi = (bounds.f_M * Psi_norm**2 * eta_dot_bound + bounds.f_G * Psi_norm
           + (bounds.f_C + bounds.f_M * psi_dot_bound) * Psi_norm**2 * eta_norm)
    J_lo = inertia_lower_bounds(chain, Psi)
    Delta, delta2_eff = robust_term(chi, u_tilde, J_lo)
    damp = sp.Integer(0)
    if damping:
        for p in veh.drift_parameters:
            damp += -k_b * (p.upper - p.lower) ** 2 * LgV[p] ** 2 * u_tilde[0]
    Kp = sp.Matrix([[kp11, kp12], [kp12, kp22]])
    tau_raw = B1_hat.inv() * (-Kp * u_tilde + Delta + Lambda + sp.Matrix([damp, 0]))
    tau, limited = torque_limit(tau_raw)
    implausible = sp.Piecewise(
        (1, sp.Or(exceeds(tau_raw[0], tau_plausible), exceeds(tau_raw[1], tau_plausible),
                  evaluate=False)),
        (0, True), evaluate=False)
    hold = sp.Max(limited[0], limited[1], evaluate=False)

    printed_rates, rates, cuts = {}, {}, {}
    for p in veh.drift_parameters:
        zeta = chain.final_zeta[p]
        printed_rates[p], _ = projection_update(p.estimate, zeta, 1, delta1, p.center,
                                                p.lower, p.upper)
        rates[p], cuts[p] = sliding_projection_update(
            p.estimate, zeta - delta1 * (p.estimate - p.center), p.lower, p.upper, hold)
    # (14) with the applied torque: the cross term of dV/dt is u~' (B1 - B1_hat) tau.
    force = Psi.T * B0 * tau
    xi, g_rates, g_cuts, g_full = {}, {}, {}, {}
    for g in veh.input_gains:
        xi[g] = u_tilde[g.channel] * force[g.channel]
        g_full[g] = g.gain * xi[g] - delta1 * (g.estimate - g.center)
        g_rates[g], g_cuts[g] = sliding_projection_update(g.estimate, g.rate_full, g.lower,
                                                          g.upper, hold)
    return DynamicLaw(
        u=u, u_tilde=u_tilde, Psi=Psi, Psi_norm=Psi_norm, B0=B0, B1=B1, B1_hat=B1_hat,
        Lambda_derived=Lambda_derived, Lambda_paper=Lambda_paper, Lambda=Lambda,
        eta_norm=eta_norm, chi=chi, J_lo=J_lo, delta2_eff=delta2_eff, Delta=Delta, LgV=LgV,
        damping=damp, tau_raw=tau_raw, tau=tau, limited=limited, implausible=implausible,
        hold=hold, drift_rates_printed=printed_rates, drift_rates=rates, drift_cuts=cuts,
        xi=xi, gain_rates=g_rates, gain_cuts=g_cuts, gain_rates_full=g_full, V_known=V,
    )
