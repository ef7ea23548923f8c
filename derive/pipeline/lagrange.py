"""A vehicle's plant, derived: M v_dot + C v + G = B tau from T, U, S and the actuator power.

The approach of ``derive/plant.py`` (the paper's car) for any :class:`Dynamics`:
Lagrange-d'Alembert with the nonholonomic map p_dot = S(p) v, p_ddot = S v_dot + S_dot v::

    M = S' M_p S,   C = S' (M_p S_dot + C_p S),   G = S' dU/dp,

with M_p(p) = d^2 T / d p_dot^2 and C_p its Christoffel matrix,
``C_p[i, j] = sum_k (dM_ij/dp_k + dM_ik/dp_j - dM_jk/dp_i) p_dot_k / 2``. For a
constant M_p (the cars) C_p = 0 and C = S' M_p S_dot as in ``derive/plant.py``;
the car with a trailer and the differential drive with an offset mass centre have
a configuration-dependent M_p. With this C, M_dot - 2 C is skew-symmetric
(Property 1): S_dot' M_p S - S' M_p S_dot is, and so is M_p_dot - 2 C_p.

The input matrix B is the Jacobian in tau of the generalized force d(power)/dv at
p_dot = S v. The law's Step 4 uses B0 = diag(1/c) B (``known_input_matrix``): the
input matrix with the unknown input gains divided out, which must be known.
"""

from __future__ import annotations

import functools

import casadi as ca
import sympy as sp

from derive.pipeline.symbols import curvature_symbols, substitute_curvature, v1, v2
from derive.pipeline.vehicle import Dynamics, Vehicle
from derive.sym2casadi import SympyToCasADi


@functools.cache
def configuration_mass_matrix(dyn: Dynamics) -> sp.ImmutableMatrix:
    """M_p(p) = d^2 T / d p_dot^2; T must be quadratic in p_dot."""
    M_p = sp.hessian(dyn.kinetic_energy, dyn.world_rates)
    if set(M_p.free_symbols) & set(dyn.world_rates):
        raise ValueError("the kinetic energy is not quadratic in the world rates")
    return sp.ImmutableMatrix(M_p)


def christoffel_matrix(M_p: sp.Matrix, p, p_dot) -> sp.Matrix:
    """C_p(p, p_dot) with C_p p_dot = M_p_dot p_dot - dT/dp and M_p_dot - 2 C_p skew."""
    n = len(p)
    C = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            C[i, j] = sp.Add(*[(sp.diff(M_p[i, j], p[k]) + sp.diff(M_p[i, k], p[j])
                                - sp.diff(M_p[j, k], p[i])) * p_dot[k] / 2
                               for k in range(n)])
    return C


def at_frame_origin(dyn: Dynamics, expr):
    """expr at x = y = heading = 0 of the reference frame.

    The kinetic energy, the constraints and the actuator power are invariant under
    planar rigid motions, so M, C and B do not depend on the frame's position and
    heading (G does, on a slope); evaluating them there first keeps the trigonometry
    small (a full ``simplify`` of the trailer's C takes ~27 s, at the origin an
    ``expand`` suffices). ``tests/test_vehicles_plant.py`` checks the invariance at
    random frames.
    """
    return expr.xreplace({c: 0 for c in dyn.frame})


@functools.cache
def input_matrix(dyn: Dynamics) -> sp.ImmutableMatrix:
    """B(q) from the virtual power of the actuators at p_dot = S v."""
    p_dot = dyn.kinematic_map * sp.Matrix([v1, v2])
    power = dyn.actuator_power.subs(dict(zip(dyn.world_rates, p_dot, strict=True)))
    force = sp.Matrix([sp.diff(power, vi) for vi in (v1, v2)])
    B = at_frame_origin(dyn, force.jacobian(sp.Matrix(dyn.torques)))
    if set(B.free_symbols) & set(dyn.torques):
        raise ValueError("the actuator power is not linear in the torques")
    return sp.ImmutableMatrix(B.applyfunc(sp.simplify))


@functools.cache
def reduced_dynamics(dyn: Dynamics) -> tuple[sp.ImmutableMatrix, ...]:
    """(M, C, G, B) of M(q) v_dot + C(q, v) v + G(p) = B(q) tau.

    M, C and B at the frame origin (functions of the shape coordinates and v),
    G in world coordinates (gravity on a slope sees the heading).
    """
    p, S = dyn.world, sp.Matrix(dyn.kinematic_map)
    p_dot = S * sp.Matrix([v1, v2])
    M_p = sp.Matrix(configuration_mass_matrix(dyn))
    S_dot = sp.zeros(*S.shape)
    for pi, pi_dot in zip(p, p_dot, strict=True):
        S_dot += sp.diff(S, pi) * pi_dot
    C_p = christoffel_matrix(M_p, p, p_dot)
    M = at_frame_origin(dyn, S.T * M_p * S).applyfunc(sp.expand)
    C = at_frame_origin(dyn, S.T * (M_p * S_dot + C_p * S)).applyfunc(sp.expand)
    G = (S.T * sp.Matrix([sp.diff(dyn.potential, pi) for pi in p])).applyfunc(sp.expand)
    return (sp.ImmutableMatrix(M), sp.ImmutableMatrix(C), sp.ImmutableMatrix(G),
            input_matrix(dyn))


def gain_vector(vehicle: Vehicle, *, plant: bool) -> list[sp.Expr]:
    """Per channel: the unknown input gain (its plant value if ``plant``), else 1."""
    gains: list[sp.Expr] = [sp.Integer(1), sp.Integer(1)]
    for g in vehicle.input_gains:
        gains[g.channel] = g.plant_value if plant else g.symbol
    return gains


@functools.cache
def known_input_matrix(vehicle: Vehicle) -> sp.ImmutableMatrix:
    """B0(q) = diag(1/c) B: the input matrix with the unknown input gains divided out.

    Raises if B0 still depends on a physical parameter: then B is not known up to
    the declared gains and the law's B1_hat (13) would need the unknown.
    """
    B = sp.Matrix(input_matrix(vehicle.dynamics))
    gains = gain_vector(vehicle, plant=True)
    B0 = sp.Matrix(2, 2, lambda i, j: sp.simplify(B[i, j] / gains[i]))
    unknown = B0.free_symbols & set(vehicle.dynamics.parameters)
    unknown -= {k.symbol for k in vehicle.known_constants}
    if unknown:
        raise ValueError(f"vehicle {vehicle.name}: B = diag(c) B0 leaves "
                         f"{sorted(map(str, unknown))} in B0; declare the unknown gain of "
                         "that channel as an InputGain")
    if B0.det() == 0:
        raise ValueError(f"vehicle {vehicle.name}: the input matrix is singular")
    return sp.ImmutableMatrix(B0)


def path_rates_from_world(vehicle: Vehicle, path_heading: sp.Symbol) -> sp.Matrix:
    """q_dot from the world kinematics p_dot = S v and the Frenet-Serret frame.

    The reference point (x, y) with heading Theta moves by S v; with the path's
    heading ``path_heading`` at s, ds/dt = (x_dot cos + y_dot sin)/(1 - curv d),
    d_dot = -x_dot sin + y_dot cos, theta_dot = Theta_dot - curv ds/dt, and the
    shape coordinates move as in p. Written in q by Theta = theta + path heading;
    a test compares it with the vehicle's fields (that they describe the same robot).
    """
    from derive.pipeline.symbols import curv, d

    dyn, q = vehicle.dynamics, vehicle.q
    x, y, heading = dyn.frame
    rates = dict(zip(dyn.world, sp.Matrix(dyn.kinematic_map) * sp.Matrix([v1, v2]),
                     strict=True))
    c, sn = sp.cos(path_heading), sp.sin(path_heading)
    s_dot = (rates[x] * c + rates[y] * sn) / (1 - curv * d)
    out = [s_dot, -rates[x] * sn + rates[y] * c, rates[heading] - curv * s_dot]
    out += [rates[qi] for qi in q[3:]]
    return sp.Matrix(out).subs(heading, q[2] + path_heading)


def _check_shape_only(vehicle: Vehicle, exprs, what: str) -> None:
    dyn = vehicle.dynamics
    allowed = set(vehicle.q[3:]) | {v1, v2} | set(dyn.parameters) | set(dyn.torques)
    extra = set().union(*[sp.sympify(e).free_symbols for e in exprs]) - allowed
    if extra:
        raise ValueError(f"vehicle {vehicle.name}: {what} depends on {sorted(map(str, extra))}; "
                         "the path-frame plant needs M, C, B of the shape coordinates only")


def plant_path(vehicle: Vehicle) -> ca.Function:
    """Path-frame plant: (q, v, tau, tau_dist, curv, theta_plant) -> (qdot, vdot), flat ground.

    q_dot = (g1 + sum b_j g3_j) u1 + g2 u2 with u = v / psi and each b_j at its plant
    value; v_dot = M^-1 (B tau + tau_dist - C v). The path frame has no world
    heading, so a nonzero slope makes v_dot NaN (use the world-frame model).
    """
    dyn = vehicle.dynamics
    M, C, _, B = reduced_dynamics(dyn)
    _check_shape_only(vehicle, [*M, *C, *B], "M, C or B")
    tau_dist = sp.symbols("tau_dist1 tau_dist2", real=True)
    rhs = B * sp.Matrix(dyn.torques) + sp.Matrix(tau_dist) - C * sp.Matrix([v1, v2])
    vdot = sp.Matrix(M).adjugate() * rhs / sp.simplify(sp.Matrix(M).det())
    u1, u2 = v1 / vehicle.psi[0], v2 / vehicle.psi[1]
    qdot = vehicle.true_fields() * u1 + vehicle.steer * u2
    qdot = substitute_curvature(qdot, 0)
    k0 = curvature_symbols(0)[0]
    blocks = {"q": ca.SX.sym("q", len(vehicle.q)), "v": ca.SX.sym("v", 2),
              "tau": ca.SX.sym("tau", 2), "tau_dist": ca.SX.sym("tau_dist", 2),
              "curv": ca.SX.sym("curv", 1), "theta_plant": ca.SX.sym("theta_plant",
                                                                      len(dyn.parameters))}
    table = {x: blocks["q"][i] for i, x in enumerate(vehicle.q)}
    table.update({v1: blocks["v"][0], v2: blocks["v"][1], k0: blocks["curv"][0]})
    table.update({t: blocks["tau"][i] for i, t in enumerate(dyn.torques)})
    table.update({t: blocks["tau_dist"][i] for i, t in enumerate(tau_dist)})
    table.update({p: blocks["theta_plant"][i] for i, p in enumerate(dyn.parameters)})
    conv = SympyToCasADi(table)
    vd = conv.matrix(vdot)
    if dyn.slope is not None:
        slope = blocks["theta_plant"][dyn.parameters.index(dyn.slope)]
        vd = ca.if_else(slope == 0, vd, ca.DM.nan(2, 1))
    names = list(blocks)
    return ca.Function(f"plant_path_{vehicle.name}", [blocks[n] for n in names],
                       [conv.matrix(qdot), vd], names, ["qdot", "vdot"])


def plant_matrices(vehicle: Vehicle) -> ca.Function:
    """(p, v, theta_plant) -> (M, C, G, B) of the vehicle, world coordinates."""
    dyn = vehicle.dynamics
    M, C, G, B = reduced_dynamics(dyn)
    blocks = {"p": ca.SX.sym("p", len(dyn.world)), "v": ca.SX.sym("v", 2),
              "theta_plant": ca.SX.sym("theta_plant", len(dyn.parameters))}
    table = {x: blocks["p"][i] for i, x in enumerate(dyn.world)}
    table.update({v1: blocks["v"][0], v2: blocks["v"][1]})
    table.update({p: blocks["theta_plant"][i] for i, p in enumerate(dyn.parameters)})
    conv = SympyToCasADi(table)
    return ca.Function(f"plant_matrices_{vehicle.name}", list(blocks.values()),
                       [conv.matrix(sp.Matrix(m)) for m in (M, C, G, B)], list(blocks),
                       ["M", "C", "G", "B"])
