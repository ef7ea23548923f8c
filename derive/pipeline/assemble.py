"""Assemble a vehicle's derived law into CasADi functions (``derive/controller.py``, generic).

The SymPy objects of Steps 1..n and 4 become one SX graph. The one piece taken by
automatic differentiation is the time derivative of the steering law alpha_{n+2}
(and of Psi), which chi needs: ``sympy.diff`` of alpha_5 grows past gigabytes
(shared NOTES). Both derivatives are affine in the drift parameters b_j through
q_dot, so |.| is convex in b and its maximum over the box [b_l, b_u]^p is at a
vertex: chi uses the maximum over the 2^p vertices (one reverse sweep gives the
gradient, shared by every vertex direction), a true upper bound as the robust
term needs. The controller never sees the true b_j.

Inputs, in call order: q (the vehicle's coordinates), v, est (drift estimates,
then input-gain estimates), ref = (v1*, d v1*/dt), path = curv0..curv<n>, p (the
run-time parameters of :func:`controller_params`) and Ts.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import casadi as ca
import sympy as sp

from derive.config import HFunction
from derive.pipeline.chain import Chain, derive_chain
from derive.pipeline.dynamic import DynamicLaw, derive_dynamic_law
from derive.pipeline.symbols import (
    R,
    Ts,
    curv,
    delta1,
    delta2,
    eps_v,
    eta_dot_bound,
    k_b,
    kappa_ts,
    kp11,
    kp12,
    kp22,
    lambda_paper,
    psi_dot_bound,
    s,
    tau_max1,
    tau_max2,
    tau_plausible,
    v1,
    v1r,
    v1r_dot,
    v2,
)
from derive.pipeline.vehicle import Vehicle
from derive.sym2casadi import SympyToCasADi


def controller_params(chain: Chain) -> tuple[sp.Symbol, ...]:
    """The run-time parameters of the generated ``p`` input, in order.

    Gains, Kp, adaptation gains, delta1, delta2, leakage centres, the known bounds,
    the known constants, R, eps_v, lambda_paper, then the Step 4 extensions and the
    bound parameters. For the paper's car this is derive.config's order exactly.
    """
    veh = chain.vehicle
    unknowns = (*veh.drift_parameters, *veh.input_gains)
    ext = (kappa_ts, *veh.dynamics.inertia_lower_bounds,
           *((k_b,) if veh.drift_parameters else ()), tau_max1, tau_max2, tau_plausible)
    return (*chain.gains, kp11, kp12, kp22, *(u.gain for u in unknowns), delta1, delta2,
            *(u.center for u in unknowns),
            *(x for kb in veh.known_bounds for x in (kb.lower, kb.upper)),
            *(k.symbol for k in veh.known_constants), R, eps_v, lambda_paper, *ext,
            *veh.dynamics.bounds.params)


def input_blocks(chain: Chain) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """The controller's input blocks and their entries."""
    veh = chain.vehicle
    return (
        ("q", veh.state_names), ("v", veh.velocity_names),
        ("est", tuple(str(e) for e in veh.estimates)), ("ref", ("v1_ref", "v1_ref_dot")),
        ("path", tuple(f"curv{k}" for k in range(veh.curvature_order + 1))),
        ("p", tuple(str(p) for p in controller_params(chain))), ("Ts", ("Ts",)),
    )


def diag_expressions(chain: Chain, law: DynamicLaw) -> dict[str, sp.Expr]:
    """The diagnostics output (names as derive.controller.DIAG_NAMES for the car)."""
    veh, n = chain.vehicle, chain.n
    diag: dict[str, sp.Expr] = {f"z{i + 2}": z for i, z in enumerate(chain.z)}
    diag[f"alpha{n + 2}"] = chain.steering_law
    diag.update({"u1": law.u1, "u_tilde1": law.u_tilde[0], "u_tilde2": law.u_tilde[1],
                 "chi": law.chi, "V_known": law.V_known})
    if veh.drift_parameters:
        diag["Pi"] = chain.Pi
        one = len(veh.drift_parameters) == 1
        for p, zeta in chain.final_zeta.items():
            diag[f"zeta{chain.tuning_steps}" + ("" if one else f"_{p.symbol}")] = zeta
    diag.update({"Lambda1": law.Lambda[0], "Lambda2": law.Lambda[1],
                 "Delta1": law.Delta[0], "Delta2": law.Delta[1],
                 "eta_dot_bound": eta_dot_bound, "psi_dot_bound": psi_dot_bound})
    for p, cut in law.drift_cuts.items():
        diag[f"{p.estimate}_cut"] = cut
    for g, cut in law.gain_cuts.items():
        diag[f"{g.estimate}_cut"] = cut
    diag.update({"tau_raw1": law.tau_raw[0], "tau_raw2": law.tau_raw[1],
                 "limited1": law.limited[0], "limited2": law.limited[1],
                 "implausible": law.implausible,
                 "delta2_eff1": law.delta2_eff[0], "delta2_eff2": law.delta2_eff[1]})
    if veh.drift_parameters:
        diag["damping_" + "_".join(str(p.symbol) for p in veh.drift_parameters)] = law.damping
    return diag


def domain_margins(chain: Chain) -> list[tuple[str, bool, str, sp.Expr]]:
    """(name, strict, text, margin) of every domain condition, the runtime's error names."""
    veh = chain.vehicle
    out = [(c.name, c.strict, c.text, c.margin) for c in veh.domain_conditions()]
    out.append(("v1_ref_at_least_eps_v", False, "v1* >= eps_v", v1r - eps_v))
    for u in (*veh.drift_parameters, *veh.input_gains):
        out.append((f"{u.estimate}_above_{u.symbol}_l", False, f"{u.estimate} >= {u.lower}",
                    u.estimate - u.lower))
        out.append((f"{u.estimate}_below_{u.symbol}_u", False, f"{u.estimate} <= {u.upper}",
                    u.upper - u.estimate))
    return out


@dataclass(frozen=True)
class VehicleBuild:
    """The CasADi functions of one vehicle's law plus what produced them."""

    vehicle: Vehicle
    controller: ca.Function
    domain: ca.Function
    inputs: tuple[tuple[str, tuple[str, ...]], ...]
    params: tuple[str, ...]
    param_defaults: dict[str, float]
    diag_names: tuple[str, ...]
    domain_names: tuple[str, ...]
    chain: Chain
    law: DynamicLaw


def symbol_table(chain: Chain, xs: dict[str, ca.SX]) -> dict[sp.Basic, ca.SX]:
    """Every symbol of the law -> its entry in the input blocks ``xs``."""
    veh = chain.vehicle
    table: dict[sp.Basic, ca.SX] = {x: xs["q"][i] for i, x in enumerate(veh.q)}
    table.update({v1: xs["v"][0], v2: xs["v"][1], v1r: xs["ref"][0], v1r_dot: xs["ref"][1],
                  Ts: xs["Ts"], curv: xs["path"][0]})
    table.update({e: xs["est"][i] for i, e in enumerate(veh.estimates)})
    for k in range(1, veh.curvature_order + 1):
        table[sp.Derivative(curv, (s, k))] = xs["path"][k]
    table.update({p: xs["p"][i] for i, p in enumerate(controller_params(chain))})
    return table


def rate_bounds(conv: SympyToCasADi, chain: Chain, law: DynamicLaw, xs: dict[str, ca.SX]
                ) -> tuple[ca.SX, ca.SX]:
    """Bounds of ||eta_dot|| and ||Psi_dot|| over the drift parameters' box, by reverse AD."""
    veh = chain.vehicle
    q, ref, path = xs["q"], xs["ref"], xs["path"]
    params, order = veh.drift_parameters, veh.curvature_order
    u1, u2 = conv(law.u[0]), conv(law.u[1])
    n_drift = len(params)
    x = ca.vertcat(*[q[i] for i in range(1, len(veh.q))], *[xs["est"][j] for j in range(n_drift)],
                   ref[0], *[path[k] for k in range(order)])
    base = [conv(veh.drift[i]) * u1 + conv(veh.steer[i]) * u2 for i in range(1, len(veh.q))]
    fields = [[conv(p.field[i]) for i in range(1, len(veh.q))] for p in params]
    est_rates = [conv(law.drift_rates_printed[p]) for p in params]

    def x_dot(b_values) -> ca.SX:
        qd = [base[i] + sum(b * fields[j][i] * u1 for j, b in enumerate(b_values))
              for i in range(len(base))]
        return ca.vertcat(*qd, *est_rates, ref[1], *[path[k + 1] * u1 for k in range(order)])

    vertices = itertools.product(*[(conv(p.lower), conv(p.upper)) for p in params])
    directions = ca.horzcat(*[x_dot(vx) for vx in vertices])

    def worst_rate(expr: ca.SX) -> ca.SX:
        rates = ca.gradient(expr, x).T @ directions
        out = ca.fabs(rates[0])
        for j in range(1, rates.numel()):
            out = ca.fmax(out, ca.fabs(rates[j]))
        return out

    alpha = conv(chain.steering_law)
    if ca.depends_on(alpha, q[0]) or ca.depends_on(alpha, path[order]):
        raise ValueError(f"the steering law depends on s other than through curv(s), or on "
                         f"curv^({order})")
    a_dot = worst_rate(alpha)
    psi_rates = [worst_rate(conv(p)) for p in veh.psi if not sp.sympify(p).is_number]
    psi_dot = psi_rates[0] if psi_rates else ca.SX(0)
    for r in psi_rates[1:]:
        psi_dot = ca.fmax(psi_dot, r)
    return ca.sqrt(ref[1] ** 2 + a_dot**2), psi_dot


def _joint_cse(outputs: list[ca.SX]) -> list[ca.SX]:
    """One ``casadi.cse`` over all outputs (as derive.controller._joint_cse)."""
    sizes = [o.numel() for o in outputs]
    merged = ca.cse(ca.vertcat(*[ca.vec(o) for o in outputs]))
    parts = ca.vertsplit(merged, [0, *itertools.accumulate(sizes)])
    return [ca.reshape(p, o.size1(), o.size2()) for p, o in zip(parts, outputs, strict=True)]


def sampled_update(est: ca.SX, rate: ca.SX, lo: ca.SX, hi: ca.SX, Ts_in: ca.SX) -> ca.SX:
    """One sample period of an update law with the projection: clamp(est + Ts*rate).

    Built in CasADi (fmin/fmax, the ops ``derive.controller``'s SymPy Min/Max become):
    SymPy's Min/Max constructors cost seconds on the trailer's rates.
    """
    return ca.fmin(ca.fmax(est + Ts_in * rate, lo), hi)


def build_vehicle_controller(vehicle: Vehicle, h: HFunction = HFunction.TAN, *,
                             damping: bool = True, name: str | None = None) -> VehicleBuild:
    """Derive ``vehicle``'s law (Steps 1..n and 4) and return it as CasADi functions."""
    chain = derive_chain(vehicle, h)
    law = derive_dynamic_law(chain, damping=damping)
    blocks = input_blocks(chain)
    xs = {block: ca.SX.sym(block, len(entries)) for block, entries in blocks}
    conv = SympyToCasADi(symbol_table(chain, xs))
    eta_dot, psi_dot = rate_bounds(conv, chain, law, xs)
    conv.bind(eta_dot_bound, eta_dot)
    conv.bind(psi_dot_bound, psi_dot)
    for sym, expr in law.placeholders.items():
        conv.bind(sym, conv(expr))

    unknowns = (*vehicle.drift_parameters, *vehicle.input_gains)
    rates = [conv(r) for r in (*law.drift_rates.values(), *law.gain_rates.values())]
    # No check_free_symbols here: the converter raises on any symbol that is not an input
    # (and walks the DAG, where free_symbols walks the tree: ~10 s on the trailer's law).
    outs = {
        "tau": conv.matrix(law.tau), "est_dot": ca.vertcat(*rates),
        "est_next": ca.vertcat(*[sampled_update(conv(u.estimate), r, conv(u.lower),
                                                conv(u.upper), xs["Ts"])
                                 for u, r in zip(unknowns, rates, strict=True)]),
    }
    diag = diag_expressions(chain, law)
    outs["diag"] = ca.vertcat(*[conv(e) for e in diag.values()])
    fname = name or f"nhtrack_{vehicle.name}" + ("" if h is HFunction.TAN else "_lin")
    names = [b for b, _ in blocks]
    controller = ca.Function(fname, [xs[b] for b in names], _joint_cse(list(outs.values())),
                             names, list(outs))
    margins = domain_margins(chain)
    dom_in = ["q", "est", "ref", "path", "p"]
    domain = ca.Function(f"{fname}_domain", [xs[b] for b in dom_in],
                         [ca.vertcat(*[conv(m[3]) for m in margins])], dom_in, ["margins"])
    params = tuple(str(p) for p in controller_params(chain))
    bounds = vehicle.dynamics.bounds
    return VehicleBuild(
        vehicle=vehicle, controller=controller, domain=domain, inputs=blocks, params=params,
        param_defaults=dict(zip((str(p) for p in bounds.params), bounds.defaults,
                                strict=True)),
        diag_names=tuple(diag), domain_names=tuple(m[0] for m in margins), chain=chain,
        law=law,
    )
