"""Lyapunov audit of Step 4: dV5/dt along the true closed loop against the bound (15).

V5 = [z2^2 + z3^2 + z4^2 + u~' M1 u~ + (bhat - b)^2/gamma1 + (chat - c)^2/gamma2] / 2
with the TRUE M (plant), b = 1/l, c = 1/r; for the offset-free law also
sum_i (what_i - w0_i)^2 / (2 gamma_w,i), with w0 any constant of the box
|w0_i| <= w_max_i (an input: the searches take it as a variable). Its time derivative is taken by
automatic differentiation along the closed loop: the path-frame model (1) of the
true robot, its dynamics (2) with the torque law (13), and the update laws (10),
(14) as the generated controller computes them. The right-hand side of (15) is
evaluated at the same states; every state where dV5/dt exceeds it is a place
where the paper's bound does not cover a term. The terms found are named and
checked: subtracting them must remove every violation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from derive.config import DeriveConfig, HFunction
from derive.controller import DIAG_NAMES, ControllerBuild, _symbol_table, build_controller
from derive.model import kinematic_fields, lie_derivative
from derive.plant import plant_functions
from derive.sym2casadi import SympyToCasADi

RHO = 0.2785  # rho = exp(-(rho + 1)), Polycarpou's constant


@dataclass(frozen=True)
class AuditResult:
    """Counts over the sampled states; ``excess`` = max(dV5/dt - bound15) etc."""

    n: int
    lambda_form: str
    violations: int
    violations_after_residuals: int
    max_excess: float
    max_excess_after_residuals: float
    max_residual_b: float
    max_residual_lambda: float


def paper_params(lambda_paper: float) -> dict[str, float]:
    """Section V's parameters, the Step 4 extensions at their paper (inert) values."""
    from derive.checks import EXTENSION_INERT
    from derive.config import EXTENSION_PARAMS

    return dict(k2=1, k3=1, k4=1, kp11=1, kp12=0, kp22=1, gamma1=1, gamma2=1, delta1=0.1,
                delta2=0.1, b0=0.91, c0=2, l_min=0.8, l_max=1.4, r_min=0.2, r_max=0.6, R=5,
                eps_v=0.1, lambda_paper=lambda_paper, m_max=2, I_max=2, Is_max=0.1,
                g_slope_max=0,
                **{str(sym): v for sym, v in zip(EXTENSION_PARAMS, EXTENSION_INERT,
                                                  strict=True)})


#: Run-time parameters of the Step 4 extensions at their inert ("paper") values: with
#: Ts = 0 (as the audits pass it) the sampled-data ones do nothing, k_b = 0 is the
#: paper's law, and no torque limit (a missing entry must not default to 0: a limit
#: tau_max = 0 zeroes the torque).
INERT_EXTENSIONS: dict[str, float] = {
    "kappa_ts": 0.0, "m_min": 0.5, "Is_min": 0.01, "k_b": 0.0,
    "tau_max1": math.inf, "tau_max2": math.inf, "tau_plausible": math.inf,
    "gamma_w1": 0.0, "gamma_w2": 0.0, "w_max1": 0.0, "w_max2": 0.0,
}


def audit_parameters(build: ControllerBuild, lambda_paper: float,
                     overrides: dict[str, float] | None = None) -> list[float]:
    """The controller's ``p`` vector of the audits: Section V's values, the bound
    parameters' defaults, the inert extensions, then ``overrides``. Every entry must
    be given a value: a parameter this module does not know raises."""
    values = {**INERT_EXTENSIONS, **build.param_defaults, **paper_params(lambda_paper),
              **(overrides or {})}
    missing = [n for n in build.params if n not in values]
    if missing:
        raise ValueError(f"no audit value for controller parameters {missing}: add them to "
                         "derive.audit.INERT_EXTENSIONS or the law's overrides")
    return [float(values[n]) for n in build.params]


#: Outputs of :func:`closed_loop_function`, in order.
#: ``damping`` is u~1 times the controller's ``damping_b`` (its contribution to dV5/dt;
#: zero at k_b = 0). ``proj_w`` is what the projection of the offset estimates adds
#: to dV5/dt, sum_i (what_i - w0_i)(what_dot_i - unprojected rate_i) / gamma_w,i
#: (<= 0 for w0 in the box; zero without offset compensation).
CLOSED_LOOP_OUTPUTS: tuple[str, ...] = ("V5", "dV5", "bound15", "R_b", "R_lambda", "Lg3V4",
                                        "chi", "damping", "proj_w")
#: Inputs of :func:`closed_loop_function`, in order.
CLOSED_LOOP_INPUTS: tuple[str, ...] = ("q", "v", "est", "ref", "path", "p", "truth", "force",
                                       "w0")


def closed_loop_function(build: ControllerBuild, *, offset: bool = False,
                         offset_sign: float = 1.0) -> ca.Function:
    """SX graph of V5, dV5/dt along the true closed loop, the bound (15) and named terms.

    Inputs ``q[4], v[2], est[4] = (bhat, chat, what1, what2), ref[2] = (v1*, dv1*/dt),
    path[4]`` (curv and its first three derivatives at s), ``p``, ``truth[6] = (m, I,
    I_s, l, r, slope)``, ``force[2]`` (a constant generalized force on (v1, v2) of the
    true robot, M v_dot + C v + G = B tau + force: friction or a push; the bound (15)
    covers it where ||force|| <= f_G) and ``w0[2]`` (the constant of the offset
    estimates' Lyapunov term); outputs :data:`CLOSED_LOOP_OUTPUTS`. The time
    derivative runs along the true plant, the update laws, v1*(t) and the path:
    d(curv^(k))/dt = curv^(k+1) ds/dt (V5 does not depend on the third derivative or
    on dv1*/dt, checked).

    ``offset``: V5 holds the offset estimates' term sum_i (what_i - w0_i)^2 / (2
    gamma_w,i) (the offset-free law; gamma_w must then be > 0). ``offset_sign`` = -1
    flips the sign of the offset estimates' update law along the closed loop (a
    negative control: the cross term then doubles instead of cancelling).
    """
    plants = {f.name(): f for f in plant_functions()}
    q, v, est = ca.SX.sym("q", 4), ca.SX.sym("v", 2), ca.SX.sym("est", 4)
    ref, path = ca.SX.sym("ref", 2), ca.SX.sym("path", 4)
    p = ca.SX.sym("p", len(build.params))
    truth = ca.SX.sym("truth", 6)  # m, I, I_s, l, r, slope
    force, w0 = ca.SX.sym("force", 2), ca.SX.sym("w0", 2)
    v1r = ref[0]
    out = build.controller(q=q, v=v, est=est, ref=ref, path=path, p=p, Ts=0)
    tau, est_dot, diag = out["tau"], out["est_dot"], out["diag"]
    est_dot = ca.vertcat(est_dot[0:2], offset_sign * est_dot[2:4])
    dg = {n: diag[i] for i, n in enumerate(DIAG_NAMES)}
    qdot, vdot = plants["plant_path"](q, v, tau, force, path[0], truth)
    M = ca.reshape(plants["plant_matrices"](ca.vertcat(0, 0, 0, q[3]), v, truth)[0], 2, 2)

    pn = {n: p[i] for i, n in enumerate(build.params)}
    b, c = 1 / truth[3], 1 / truth[4]
    psi11 = (1 - path[0] * q[1]) / ca.cos(q[2])
    Psi = ca.diag(ca.vertcat(psi11, 1))
    M1 = Psi.T @ M @ Psi
    ut = ca.vertcat(dg["u_tilde1"], dg["u_tilde2"])
    V5 = (dg["V_known"] + 0.5 * ut.T @ M1 @ ut + 0.5 * (est[0] - b) ** 2 / pn["gamma1"]
          + 0.5 * (est[1] - c) ** 2 / pn["gamma2"])
    gw = ca.vertcat(pn["gamma_w1"], pn["gamma_w2"])
    w_tilde = est[2:4] - w0
    proj_w = ca.SX(0)
    if offset:
        V5 += 0.5 * ca.sum1(w_tilde**2 / gw)
        # The unprojected rate of the update law is -gamma_w u~ (derive.step4), so the
        # projection's part of dV5/dt is w_tilde' (what_dot + gamma_w u~) / gamma_w.
        proj_w = ca.sum1(w_tilde * (est_dot[2:4] - offset_sign * -gw * ut) / gw)
    if ca.depends_on(V5, path[3]) or ca.depends_on(V5, ref[1]):
        raise ValueError("V5 depends on the third curvature derivative or on dv1*/dt, "
                         "whose rates the audit does not model")
    X = ca.vertcat(q, v, est, path[:3], v1r)
    Xdot = ca.vertcat(qdot, vdot, est_dot, path[1:] * qdot[0], ref[1])
    dV5 = ca.jtimes(V5, X, Xdot)

    z2, z3, z4 = dg["z2"], dg["z3"], dg["z4"]
    d1 = pn["delta1"]
    Kp = ca.vertcat(ca.horzcat(pn["kp11"], pn["kp12"]), ca.horzcat(pn["kp12"], pn["kp22"]))
    bound = (-(pn["k2"] * z2**2 + pn["k3"] * z3**2 + pn["k4"] * z4**2) * v1r
             - d1 / (2 * pn["gamma1"]) * (est[0] - b) ** 2 - ut.T @ Kp @ ut
             - d1 / (2 * pn["gamma2"]) * (est[1] - c) ** 2
             + d1 / (2 * pn["gamma1"]) * (b - pn["b0"]) ** 2
             + d1 / (2 * pn["gamma2"]) * (c - pn["c0"]) ** 2 + (RHO + 1) * pn["delta2"])

    # Residual terms named by the derivation (see derive.step4): Lambda_1 uses bhat
    # where dV4/dt has the unknown b, leaving ut1 (b - bhat) L_g3 V4; and the paper's
    # printed Lambda_1 differs from the exact cancelling one.
    tl = build.torque_law
    xs = {"q": q, "v": v, "est": est, "ref": ref, "path": path, "p": p, "Ts": ca.SX(0)}
    conv = SympyToCasADi(_symbol_table(DeriveConfig(), xs))
    Lg3V4 = conv(lie_derivative(tl.V4_known, kinematic_fields().g3))
    residual_b = ut[0] * (b - est[0]) * Lg3V4
    lam_derived = conv(tl.Lambda_derived[0])
    residual_lambda = ut[0] * (dg["Lambda1"] - lam_derived)
    # The R_b damping of the corrected law enters dV5/dt as u~1 damping_b (the part
    # (c - chat) of B1 B1_hat^-1 is cancelled by (14), which uses the applied torque).
    damping = ut[0] * dg["damping_b"] if "damping_b" in dg else ca.SX(0)
    return ca.Function("closed_loop_audit", [q, v, est, ref, path, p, truth, force, w0],
                       [V5, dV5, bound, residual_b, residual_lambda, Lg3V4, dg["chi"],
                        damping, proj_w],
                       list(CLOSED_LOOP_INPUTS), list(CLOSED_LOOP_OUTPUTS))


def _closed_loop(build: ControllerBuild) -> ca.Function:
    """The sampled audit's slice of the closed loop: a circle of curvature kappa, v1* constant."""
    f = closed_loop_function(build)
    q, v, est = ca.SX.sym("q", 4), ca.SX.sym("v", 2), ca.SX.sym("est", 2)
    p, truth = ca.SX.sym("p", len(build.params)), ca.SX.sym("truth", 6)
    kappa, v1r = ca.SX.sym("kappa"), ca.SX.sym("v1r")
    # The paper's law and its variants without offset compensation: what = 0, no force.
    outs = f(q, v, ca.vertcat(est, 0, 0), ca.vertcat(v1r, 0), ca.vertcat(kappa, 0, 0, 0), p,
             truth, ca.DM.zeros(2), ca.DM.zeros(2))
    return ca.Function("audit", [q, v, est, p, truth, kappa, v1r], list(outs[:5]))


def lyapunov_audit(n: int = 2000, seed: int = 15, lambda_paper: float = 0.0,
                   build: ControllerBuild | None = None, drop_constant: bool = False
                   ) -> AuditResult:
    """Sample states of the paper's scenario region and compare dV5/dt with (15).

    ``drop_constant`` removes every constant of (15) (the (rho + 1) delta2 budget of
    the robust terms and the leakage terms in (b - b0)^2, (c - c0)^2), leaving a
    negative definite bound that cannot hold near the origin: a negative control
    showing that the audit detects an inequality that does not hold.
    """
    build = build or build_controller(DeriveConfig(h=HFunction.TAN))
    f = _closed_loop(build)
    a5 = DIAG_NAMES.index("alpha5")

    def alpha5_of(q, est, pvec):
        out = build.controller(q=q, v=[0, 0], est=[*est, 0, 0], ref=[3.0, 0],
                               path=[0.2, 0, 0, 0], p=pvec, Ts=0)
        return out["diag"][a5]
    rng = np.random.default_rng(seed)
    params = paper_params(lambda_paper)
    pvec = audit_parameters(build, lambda_paper)
    truth = [1.0, 1.0, 0.05, 1.3, 0.4, 0.0]
    viol = viol_after = 0
    max_ex = max_ex_after = max_rb = max_rl = -np.inf
    for _ in range(n):
        q = [rng.uniform(0, 30), rng.uniform(-2.5, 2.5), rng.uniform(-1.2, 1.2),
             rng.uniform(-1.2, 1.2)]
        est = [rng.uniform(1 / 1.4, 1 / 0.8), rng.uniform(1 / 0.6, 1 / 0.2)]
        # Sample u~ = u - eta directly, over many scales: the robust term Delta is
        # quadratic in u~ near zero while the residual terms are linear, so small
        # tracking errors are where an uncovered term shows.
        u_t = rng.normal(size=2) * 10.0 ** rng.uniform(-6, 1)
        alpha5 = float(alpha5_of(q, est, pvec))
        psi11 = (1 - 0.2 * q[1]) / np.cos(q[2])
        v = [(3.0 + u_t[0]) * psi11, alpha5 + u_t[1]]
        _, dV5, bound, rb, rl = (float(x) for x in f(q, v, est, pvec, truth, 0.2, 3.0))
        if drop_constant:
            b, c, d1 = 1 / truth[3], 1 / truth[4], params["delta1"]
            bound -= ((RHO + 1) * params["delta2"] + d1 / 2 * (b - params["b0"]) ** 2
                      / params["gamma1"] + d1 / 2 * (c - params["c0"]) ** 2 / params["gamma2"])
        excess = dV5 - bound
        after = dV5 - rb - rl - bound
        tol = 1e-9 * max(1.0, abs(dV5), abs(bound))
        viol += excess > tol
        viol_after += after > tol
        max_ex, max_ex_after = max(max_ex, excess), max(max_ex_after, after)
        max_rb, max_rl = max(max_rb, abs(rb)), max(max_rl, abs(rl))
    return AuditResult(
        n=n, lambda_form="paper" if lambda_paper else "derived", violations=int(viol),
        violations_after_residuals=int(viol_after), max_excess=float(max_ex),
        max_excess_after_residuals=float(max_ex_after), max_residual_b=float(max_rb),
        max_residual_lambda=float(max_rl),
    )

