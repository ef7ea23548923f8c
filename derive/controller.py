"""Assemble the derived controller into CasADi functions.

The SymPy objects of Steps 1-4 are converted to one SX graph; the only piece
computed by automatic differentiation is d(alpha_5)/dt, which chi needs through
||eta_dot||, and d(Psi)/dt (reverse-mode gradients dotted with q_dot). Both
depend on q_dot, and q_dot depends on the unknown b = 1/l
(theta_dot = -curv u1 + b u1 (1 - curv d) tan(beta)/cos(theta)). The controller
may not use the true b, so it bounds instead: the derivatives are
affine in b, their absolute value is convex in b, and the maximum over
b in [b_l, b_u] = [1/l_max, 1/l_min] is attained at an end point. chi uses
max(|.|(b_l), |.|(b_u)) -- a true upper bound, as the robust term needs.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import casadi as ca
import sympy as sp

from derive.backstepping import Backstepping, bhat, derive_backstepping, v1r
from derive.config import (
    CONTROLLER_PARAMS,
    DeriveConfig,
    HFunction,
    R,
    Ts,
    eps_v,
    v1,
    v2,
)
from derive.model import CURV_ORDER, beta, curv, d, s, theta
from derive.step4 import (
    TorqueLaw,
    b_l,
    b_u,
    c_l,
    c_u,
    chat,
    derive_torque_law,
    eta_dot_bound,
    psi_dot_bound,
    v1r_dot,
    w_max,
    what,
)
from derive.sym2casadi import SympyToCasADi

#: Input blocks of the generated controller, in call order, with their entries.
INPUTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("q", ("s", "d", "theta", "beta")),
    ("v", ("v1", "v2")),
    ("est", ("bhat", "chat", "what1", "what2")),
    ("ref", ("v1_ref", "v1_ref_dot")),
    ("path", tuple(f"curv{k}" for k in range(CURV_ORDER + 1))),
    ("p", ()),  # filled from the parameter list
    ("Ts", ("Ts",)),
)
DIAG_NAMES: tuple[str, ...] = (
    "z2", "z3", "z4", "alpha5", "u1", "u_tilde1", "u_tilde2", "chi", "V_known", "Pi",
    "zeta2", "Lambda1", "Lambda2", "Delta1", "Delta2", "eta_dot_bound", "psi_dot_bound",
    "bhat_cut", "chat_cut", "tau_raw1", "tau_raw2", "limited1", "limited2", "implausible",
    "delta2_eff1", "delta2_eff2", "damping_b", "what_cut1", "what_cut2",
)
#: Domain margins; a margin must be > 0 (strict) or >= 0 for the state to be valid.
DOMAIN_MARGINS: tuple[tuple[str, bool, str], ...] = (
    ("d_within_R", True, "|d| < R"),
    ("theta_within_half_pi", True, "|theta| < pi/2"),
    ("beta_within_half_pi", True, "|beta| < pi/2"),
    ("one_minus_curv_d_positive", True, "1 - curv*d > 0"),
    ("v1_ref_at_least_eps_v", False, "v1* >= eps_v"),
    ("bhat_above_b_l", False, "bhat >= 1/l_max"),
    ("bhat_below_b_u", False, "bhat <= 1/l_min"),
    ("chat_above_c_l", False, "chat >= 1/r_max"),
    ("chat_below_c_u", False, "chat <= 1/r_min"),
    ("what1_within_w_max1", False, "|what1| <= w_max1"),
    ("what2_within_w_max2", False, "|what2| <= w_max2"),
)


@dataclass(frozen=True)
class ControllerBuild:
    """The CasADi functions of one controller variant plus what produced them."""

    controller: ca.Function
    domain: ca.Function
    params: tuple[str, ...]
    param_defaults: dict[str, float]
    backstepping: Backstepping
    torque_law: TorqueLaw


def sampled_update(est: sp.Expr, rate: sp.Expr, lo: sp.Expr, hi: sp.Expr) -> sp.Expr:
    """One sample period of an update law with the projection: clamp(est + Ts*rate)."""
    # evaluate=False: Min/Max would try to order their huge arguments symbolically.
    return sp.Min(sp.Max(est + Ts * rate, lo, evaluate=False), hi, evaluate=False)


def _symbol_table(cfg: DeriveConfig, xs: dict[str, ca.SX]) -> dict[sp.Basic, ca.SX]:
    q, v, est, ref, path, p = (xs[k] for k in ("q", "v", "est", "ref", "path", "p"))
    table: dict[sp.Basic, ca.SX] = {
        s: q[0], d: q[1], theta: q[2], beta: q[3], v1: v[0], v2: v[1],
        bhat: est[0], chat: est[1], what[0]: est[2], what[1]: est[3],
        v1r: ref[0], v1r_dot: ref[1], Ts: xs["Ts"],
        curv: path[0],
    }
    for k in range(1, CURV_ORDER + 1):
        table[sp.Derivative(curv, (s, k))] = path[k]
    for i, sym in enumerate(CONTROLLER_PARAMS + cfg.bounds.params):
        table[sym] = p[i]
    return table


def _alpha5_and_psi_rates(conv: SympyToCasADi, bs: Backstepping, tl: TorqueLaw,
                          xs: dict[str, ca.SX], bhat_dot: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Bounds of |d alpha5/dt| and |d Psi11/dt| over b in {b_l, b_u}, by forward AD."""
    q, est, ref, path = xs["q"], xs["est"], xs["ref"], xs["path"]
    u1 = conv(tl.u1)
    kd = 1 - path[0] * q[1]
    s_dot = u1
    d_dot = u1 * kd * ca.tan(q[2])
    beta_dot = xs["v"][1]

    def theta_dot(b):
        return -path[0] * u1 + b * u1 * kd * ca.tan(q[3]) / ca.cos(q[2])

    bl, bu = conv(b_l), conv(b_u)
    x = ca.vertcat(q[1], q[2], q[3], est[0], ref[0], path[0], path[1], path[2])

    def x_dot(b):
        return ca.vertcat(d_dot, theta_dot(b), beta_dot, bhat_dot, ref[1],
                          path[1] * s_dot, path[2] * s_dot, path[3] * s_dot)

    alpha5 = conv(bs.alpha5)
    if ca.depends_on(alpha5, q[0]) or ca.depends_on(alpha5, path[3]):
        raise ValueError("alpha5 depends on s other than through curv(s), or on curv'''")
    # One reverse sweep gives the gradient, shared by both end points of b
    # (1386 instructions in all, against 1700 with two forward directions).
    directions = ca.horzcat(x_dot(bl), x_dot(bu))
    rates = ca.gradient(alpha5, x).T @ directions
    a5_dot = ca.fmax(ca.fabs(rates[0]), ca.fabs(rates[1]))
    psi = conv(tl.Psi11)
    prates = ca.gradient(psi, x).T @ directions
    psi_dot = ca.fmax(ca.fabs(prates[0]), ca.fabs(prates[1]))
    eta_dot = ca.sqrt(ref[1] ** 2 + a5_dot**2)
    return eta_dot, psi_dot


def law_expressions(tl: TorqueLaw) -> dict[str, sp.Matrix]:
    """The controller's outputs tau, est_dot and est_next as SymPy matrices."""
    return {
        "tau": tl.tau,
        "est_dot": sp.Matrix([tl.bhat_dot, tl.chat_dot, *tl.what_dot]),
        "est_next": sp.Matrix([sampled_update(bhat, tl.bhat_dot, b_l, b_u),
                               sampled_update(chat, tl.chat_dot, c_l, c_u),
                               *[sampled_update(what[i], tl.what_dot[i], -w_max[i], w_max[i])
                                 for i in range(2)]]),
    }


def diag_expressions(bs: Backstepping, tl: TorqueLaw) -> dict[str, sp.Expr]:
    """The diagnostics output, in the order of DIAG_NAMES."""
    diag = {
        "z2": bs.z2, "z3": bs.z3, "z4": bs.z4, "alpha5": bs.alpha5, "u1": tl.u1,
        "u_tilde1": tl.u_tilde[0], "u_tilde2": tl.u_tilde[1], "chi": tl.chi,
        "V_known": tl.V4_known, "Pi": bs.Pi, "zeta2": bs.zeta2,
        "Lambda1": tl.Lambda[0], "Lambda2": tl.Lambda[1],
        "Delta1": tl.Delta[0], "Delta2": tl.Delta[1],
        "eta_dot_bound": eta_dot_bound, "psi_dot_bound": psi_dot_bound,
        "bhat_cut": tl.bhat_cut, "chat_cut": tl.chat_cut,
        "tau_raw1": tl.tau_raw[0], "tau_raw2": tl.tau_raw[1],
        "limited1": tl.limited[0], "limited2": tl.limited[1], "implausible": tl.implausible,
        "delta2_eff1": tl.delta2_eff[0], "delta2_eff2": tl.delta2_eff[1],
        "damping_b": tl.damping_b, "what_cut1": tl.what_cut[0], "what_cut2": tl.what_cut[1],
    }
    if tuple(diag) != DIAG_NAMES:
        raise ValueError("diag expressions out of step with DIAG_NAMES")
    return diag


def _joint_cse(outputs: list[ca.SX]) -> list[ca.SX]:
    """Common-subexpression elimination across all outputs at once.

    The SymPy-to-SX conversion shares identical SymPy subtrees, but the AD graph
    and the torque law rebuild nodes such as cos(theta) separately; one joint
    ``casadi.cse`` merges them (2164 -> 1700 instructions for the paper's law).
    """
    sizes = [o.numel() for o in outputs]
    merged = ca.cse(ca.vertcat(*[ca.vec(o) for o in outputs]))
    parts = ca.vertsplit(merged, [0, *itertools.accumulate(sizes)])
    return [ca.reshape(p, o.size1(), o.size2()) for p, o in zip(parts, outputs, strict=True)]


def build_controller(cfg: DeriveConfig, *, damping: bool = True, offset: bool = True
                     ) -> ControllerBuild:
    """Derive the controller of the paper and return it as CasADi functions.

    ``damping=False``, ``offset=False``: without the R_b damping, without the offset
    compensation of Step 4 (see :func:`derive.step4.derive_torque_law`; for measuring
    their cost only: the inputs and outputs stay the same).
    """
    bs = derive_backstepping(cfg.h)
    tl = derive_torque_law(bs, cfg.bounds, damping=damping, offset=offset)
    params = tuple(str(p) for p in CONTROLLER_PARAMS + cfg.bounds.params)
    sizes = {name: len(entries) for name, entries in INPUTS}
    sizes["p"] = len(params)
    xs = {name: ca.SX.sym(name, n) for name, n in sizes.items()}
    conv = SympyToCasADi(_symbol_table(cfg, xs))

    # chi bounds d(alpha5)/dt along (10) as printed: the torque is the paper's law.
    bhat_dot = conv(tl.bhat_dot_printed)
    eta_dot, psi_dot = _alpha5_and_psi_rates(conv, bs, tl, xs, bhat_dot)
    conv.bind(eta_dot_bound, eta_dot)
    conv.bind(psi_dot_bound, psi_dot)
    for sym, expr in tl.placeholders.items():
        conv.bind(sym, conv(expr))

    exprs = law_expressions(tl)
    diag_exprs = diag_expressions(bs, tl)
    conv.check_free_symbols([*exprs.values(), *diag_exprs.values()], "the controller")
    outs = {k: conv.matrix(m) for k, m in exprs.items()}
    outs["diag"] = ca.vertcat(*[conv(e) for e in diag_exprs.values()])

    in_names = [name for name, _ in INPUTS]
    name = cfg.name if cfg.h is HFunction.TAN else f"{cfg.name}_lin"
    controller = ca.Function(name, [xs[n] for n in in_names], _joint_cse(list(outs.values())),
                             in_names, list(outs))

    margins = [
        R - sp.Abs(d), sp.pi / 2 - sp.Abs(theta), sp.pi / 2 - sp.Abs(beta), 1 - curv * d,
        v1r - eps_v, bhat - b_l, b_u - bhat, chat - c_l, c_u - chat,
        w_max[0] - sp.Abs(what[0]), w_max[1] - sp.Abs(what[1]),
    ]
    conv.check_free_symbols(margins, "the domain margins")
    dom_in = ["q", "est", "ref", "path", "p"]
    domain = ca.Function(f"{cfg.name}_domain", [xs[n] for n in dom_in],
                         [ca.vertcat(*[conv(m) for m in margins])], dom_in, ["margins"])
    return ControllerBuild(
        controller=controller, domain=domain, params=params,
        param_defaults=dict(zip(params[len(CONTROLLER_PARAMS):], cfg.bounds.defaults,
                                strict=True)),
        backstepping=bs, torque_law=tl,
    )
