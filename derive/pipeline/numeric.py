"""Numbers for any vehicle's derived objects: seeded random points and 50-digit checks.

``derive.checks`` for the paper's car, generic: the symbols of a point come from
the vehicle's description (its coordinates and bounds, its unknowns, the chain's
gains), and the nominal identity of the backstepping is checked along the
vehicle's kinematic model (``derive.crosscheck.dV4_identity`` for any chain).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator, Sequence

import mpmath
import numpy as np
import sympy as sp

from derive.pipeline.chain import Chain
from derive.pipeline.symbols import (
    R,
    Ts,
    curvature_symbols,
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
    substitute_curvature,
    tau_max1,
    tau_max2,
    tau_plausible,
    v1,
    v1r,
    v1r_dot,
    v2,
)

DPS = 50
#: A free value of the steering input u2 (set to the steering law for the identity).
u2_free = sp.Symbol("u2", real=True)


def mp_function(expr, order: int) -> Callable[[dict], mpmath.mpf]:
    """Compile an expression (or a list of them: one CSE pass for all, faster than
    one each) to an mpmath function of a point {symbol: value}."""
    many = isinstance(expr, (list, tuple))
    exprs = [substitute_curvature(sp.sympify(e), order, evaluate=False)
             for e in (expr if many else [expr])]
    syms = tuple(sorted(set().union(*[e.free_symbols for e in exprs]), key=str))
    # order="none": sympy.cse's canonical ordering costs ~4x the rest on the torque law.
    f = sp.lambdify(syms, exprs if many else exprs[0], modules="mpmath",
                    cse=lambda e: sp.cse(e, order="none", list=False))

    def call(point: dict) -> mpmath.mpf:
        missing = [x for x in syms if x not in point]
        if missing:
            raise ValueError(f"the point has no value for {sorted(map(str, missing))}")
        with mpmath.workdps(max(DPS, mpmath.mp.dps)):
            return f(*[mpmath.mpf(point[x]) for x in syms])

    return call


def numeric_function(expr: sp.Expr) -> Callable[[dict], float]:
    """A float function of a point for a small expression (xreplace would sympify every
    value and deduce its assumptions: milliseconds per point)."""
    syms = sorted(sp.sympify(expr).free_symbols, key=str)
    f = sp.lambdify(syms, expr, "math")
    return lambda pt: float(f(*[pt[x] for x in syms]))


def random_points(chain: Chain, seed: int, n: int, *, margin: float = 0.9) -> Iterator[dict]:
    """Seeded random points inside the vehicle's domain, with random gains and bounds.

    Bounded coordinates in (-margin, margin) times their bound, the known bounds
    drawn in their sample range, the estimates and the true unknowns inside the
    bounds they imply, the Step 4 extensions at their inert values (Ts = 0).
    """
    veh = chain.vehicle
    rng = np.random.default_rng(seed)
    curvs = curvature_symbols(veh.curvature_order)
    unknowns = (*veh.drift_parameters, *veh.input_gains)
    bounds = {c.symbol: numeric_function(c.bound) for c in veh.coordinates if c.bound is not None}
    limits = {u: (numeric_function(u.lower), numeric_function(u.upper)) for u in unknowns}
    for _ in range(n):
        pt: dict = {R: rng.uniform(2.0, 10.0)}
        for kb in veh.known_bounds:
            lo, hi = sorted(rng.uniform(*kb.sample, 2))
            pt[kb.lower], pt[kb.upper] = lo, hi + 0.05 * (kb.sample[1] - kb.sample[0])
        for kc in veh.known_constants:
            pt[kc.symbol] = rng.uniform(*kc.sample)
        for c in veh.coordinates:
            pt[c.symbol] = (rng.uniform(-margin, margin) * bounds[c.symbol](pt)
                            if c.symbol in bounds else rng.uniform(0.0, 30.0))
        pt[curvs[0]] = rng.uniform(-0.9, 0.9) / pt[R]
        for k in curvs[1:]:
            pt[k] = rng.normal(0, 0.05)
        if 1 - pt[curvs[0]] * pt[veh.q[1]] < 0.1:  # keep 1 - curv d > 0 with a margin
            pt[curvs[0]] = 0.45 / pt[veh.q[1]]
        for u in unknowns:
            lo, hi = limits[u][0](pt), limits[u][1](pt)
            pt[u.estimate], pt[u.symbol], pt[u.center] = rng.uniform(lo, hi, 3)
            pt[u.gain] = rng.uniform(0.2, 3.0)
        for p in veh.drift_parameters:
            pt[p.rate] = rng.normal(0, 1.0)
        for g in veh.input_gains:
            pt[g.rate_full] = rng.normal(0, 1.0)
        for k in chain.gains:
            pt[k] = rng.uniform(0.3, 3.0)
        pt.update({
            v1r: rng.uniform(0.5, 5.0), v1r_dot: rng.normal(0, 0.5), u2_free: rng.normal(0, 2),
            v1: rng.normal(0, 3), v2: rng.normal(0, 1),
            kp11: rng.uniform(0.5, 3), kp12: rng.uniform(-0.2, 0.2), kp22: rng.uniform(0.5, 3),
            delta1: rng.uniform(0.01, 1), delta2: rng.uniform(0.01, 1), eps_v: 0.1,
            lambda_paper: 0.0, eta_dot_bound: abs(rng.normal(0, 3)),
            psi_dot_bound: abs(rng.normal(0, 1)), kappa_ts: 0.0, k_b: 0.0,
            tau_max1: 1e30, tau_max2: 1e30, tau_plausible: 1e30, Ts: 0.0,
        })
        for j in veh.dynamics.inertia_lower_bounds:
            pt[j] = rng.uniform(0.01, 0.5)
        for sym, default in zip(veh.dynamics.bounds.params, veh.dynamics.bounds.defaults,
                                strict=True):
            pt[sym] = default
        yield pt


def rel_diff(a, b) -> float:
    """|a - b| / max(1, |a|, |b|): relative for large values, absolute near zero."""
    return float(abs(a - b) / max(1, abs(a), abs(b)))


def nominal_identity(chain: Chain, n: int = 6, seed: int = 4,
                     points: Sequence[dict] | None = None) -> float:
    """Max relative |dV/dt along the kinematic model - the claimed dV/dt| at 50 digits.

    V = sum z_i^2 / 2 + sum_j (bhat_j - b_j)^2 / (2 gamma_j); dV/dt by the chain rule
    along q_dot = (g1 + sum b_j g3_j) v1* + g2 u2 with the true b_j, u2 = the
    steering law, every bhat_dot_j free; the claim is
    -sum k_i z_i^2 v1* + z_n Pi + sum_j [z_n (dz_n/dbhat_j) bhat_dot_j
    + (bhat_j - b_j)(bhat_dot_j - zeta_j)/gamma_j]: with the true parameter and
    no disturbance, dV/dt equals its target, the estimate terms aside.
    """
    veh, order = chain.vehicle, chain.vehicle.curvature_order
    params = veh.drift_parameters
    V = chain.V() + sp.Add(*[(p.estimate - p.symbol) ** 2 / (2 * p.gain) for p in params])
    fields = sp.Matrix(veh.drift)
    for p in params:
        fields += p.symbol * sp.Matrix(p.field)
    qdot = fields * v1r + sp.Matrix(veh.steer) * u2_free
    grad = [mp_function(sp.diff(V, x), order) for x in veh.q]
    qdot_fns = [mp_function(e, order) for e in qdot]
    dest = [(mp_function(sp.diff(V, p.estimate), order), p.rate) for p in params]
    alpha = mp_function(chain.steering_law, order)
    claim = mp_function(chain.dV_claimed, order)
    worst = 0.0
    with mpmath.workdps(DPS):
        for pt in points if points is not None else random_points(chain, seed, n):
            pt = dict(pt)
            pt[u2_free] = alpha(pt)
            lhs = sum(g(pt) * qd(pt) for g, qd in zip(grad, qdot_fns, strict=True))
            lhs += sum(f(pt) * mpmath.mpf(pt[rate]) for f, rate in dest)
            worst = max(worst, rel_diff(lhs, claim(pt)))
    return worst



def controller_inputs(build, pt: dict) -> list[list[float]]:
    """The compiled law's input blocks (derive.pipeline.assemble) at a point of
    :func:`random_points`."""
    veh = build.vehicle
    from derive.pipeline.assemble import controller_params

    return [
        [float(pt[x]) for x in veh.q], [float(pt[v1]), float(pt[v2])],
        [float(pt[e]) for e in veh.estimates], [float(pt[v1r]), float(pt[v1r_dot])],
        [float(pt[k]) for k in curvature_symbols(veh.curvature_order)],
        [float(pt[p]) for p in controller_params(build.chain)], [float(pt[Ts])],
    ]


def steering_rate_check(build, n: int = 6, seed: int = 14) -> list[tuple[float, float, float]]:
    """chi's AD bound of |d alpha/dt| against central differences, at random states.

    Along the true kinematics with the drift parameters inside their box (three
    random values) and at its corners, the compiled steering law is moved by +-h
    (Richardson-extrapolated from h = 1e-7 and 5e-8: near the domain's edge the
    rates reach 1e8 and an h^2 error is 1 % at h = 1e-6). Returns per state
    (bound, largest rate inside, largest rate at a corner): the bound must hold for
    both and be attained at a corner.
    """
    chain, veh = build.chain, build.vehicle
    order = veh.curvature_order
    curvs = curvature_symbols(order)
    u1, u2 = build.law.u
    fields = sp.Matrix(veh.drift)
    for p in veh.drift_parameters:
        fields += p.symbol * sp.Matrix(p.field)
    exprs = [f * u1 + g * u2 for f, g in zip(fields, veh.steer, strict=True)]
    exprs += [chain.final_zeta[p] - delta1 * (p.estimate - p.center)
              for p in veh.drift_parameters]  # (10) inside its bounds
    exprs += [curvs[k + 1] * u1 for k in range(order)]
    fns = [numeric_function(substitute_curvature(e, order)) for e in exprs]
    nq, nb = len(veh.q), len(veh.drift_parameters)
    ia = build.diag_names.index(f"alpha{chain.n + 2}")
    ie = build.diag_names.index("eta_dot_bound")

    def alpha(args) -> float:
        return float(np.array(build.controller(*args)[3]).ravel()[ia])

    def moved(args, rates, sign, h):
        q, v, est, ref, path, p, ts = args
        qd, ed, pd = rates
        return [[x + sign * h * r for x, r in zip(q, qd, strict=True)], v,
                [x + sign * h * r for x, r in zip(est, ed, strict=True)],
                [ref[0] + sign * h * ref[1], ref[1]],
                [x + sign * h * r for x, r in zip(path, pd, strict=True)], p, ts]

    rng = np.random.default_rng(seed + 1)
    out = []
    for pt in random_points(chain, seed, n, margin=0.7):
        args = controller_inputs(build, pt)
        diag = np.array(build.controller(*args)[3]).ravel()
        bound = math.sqrt(max(diag[ie] ** 2 - pt[v1r_dot] ** 2, 0.0))
        ends = [(numeric_function(p.lower)(pt), numeric_function(p.upper)(pt))
                for p in veh.drift_parameters]
        found = {}
        for kind, candidates in (("inside", [[rng.uniform(*e) for e in ends] for _ in range(3)]),
                                 ("corner", [list(c) for c in itertools.product(*ends)])):
            for b_values in candidates:
                at = dict(zip((p.symbol for p in veh.drift_parameters), b_values, strict=True))
                r = [f({**pt, **at}) for f in fns]
                rates = (r[:nq], r[nq:nq + nb] + [0.0] * len(veh.input_gains),
                         [*r[nq + nb:], 0.0])
                d1, d2 = ((alpha(moved(args, rates, 1, h)) - alpha(moved(args, rates, -1, h)))
                          / (2 * h) for h in (1e-7, 5e-8))
                found[kind] = max(found.get(kind, 0.0), abs((4 * d2 - d1) / 3))
        out.append((bound, found["inside"], found["corner"]))
    return out
