"""Per vehicle: the plant derived from its Lagrangian, and the bounds the law relies on.

* the front-drive car's M, C, G, B and path-frame plant equal derive/plant.py's;
* M, C, B do not depend on the frame's position and heading (the reduction
  evaluates them at the origin), M_dot - 2 C is skew-symmetric (Property 1);
* the path-frame fields the law is derived from are the world kinematics S(p) v
  seen in the Frenet frame (the vehicle's two descriptions are one robot);
* ||M|| <= f_M, ||C|| <= f_C, ||G|| <= f_G on the box of plant parameters the bounds
  claim (assumption 2), at random states and then from the tightest of them by a
  local search for the worst case;
* B is diag(c) B0 with B0 known: a vehicle that declares too few input gains is
  refused, naming the parameter left in B0.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.optimize
import sympy as sp

from derive.pipeline import lagrange
from derive.pipeline.symbols import curv, curvature_symbols, v1, v2
from derive.vehicles import VEHICLES, vehicle

NAMES = list(VEHICLES)


def _box(veh):
    """(parameter, lower(pt), upper(pt)) of the box the bounds claim to hold on."""
    out = []
    for p, lo, hi in veh.dynamics.bounds.holds_on:
        fns = []
        for e in (lo, hi):
            syms = sorted(sp.sympify(e).free_symbols, key=str)
            fns.append((syms, sp.lambdify(syms, e, "math")))
        out.append((p, *fns))
    return out


def _value(fn, pt):
    syms, f = fn
    return float(f(*[pt[x] for x in syms]))


def _shape_and_params(veh, rng):
    """A random state (shape coordinates, v) and plant parameters in the bounds' box."""
    pt = {x: rng.uniform(-1.45, 1.45) for x in veh.q[3:]}
    pt.update({v1: rng.normal(0, 3), v2: rng.normal(0, 2)})
    for kb in veh.known_bounds:
        pt[kb.lower] = rng.uniform(*kb.sample)
        pt[kb.upper] = pt[kb.lower] * rng.uniform(1.05, 2.0)
    pt.update({k.symbol: rng.uniform(*k.sample) for k in veh.known_constants})
    pt.update({p: rng.uniform(0.05, 3.0) for p in veh.dynamics.bounds.params})
    for p, lo, hi in _box(veh):
        a, b = _value(lo, pt), _value(hi, pt)
        pt[p] = rng.uniform(max(a, 1e-3), b) if b > a else a
    for p in veh.dynamics.parameters:
        pt.setdefault(p, rng.uniform(0.1, 1.0))
    return pt


def test_front_drive_car_plant_equals_derive_plant():
    from derive import plant

    veh = vehicle("front_drive_car")
    new_m, old_m = lagrange.plant_matrices(veh), plant.plant_matrices()
    new_p, old_p = lagrange.plant_path(veh), plant.plant_path()
    rng = np.random.default_rng(1)
    for _ in range(50):
        pw = [*rng.normal(0, 5, 2), rng.uniform(-3, 3), rng.uniform(-1.5, 1.5)]
        v = rng.normal(0, 2, 2)
        theta = [*rng.uniform(0.2, 3, 5), rng.choice([0.0, rng.uniform(-0.5, 0.5)])]
        for a, b in zip(new_m(pw, v, theta), old_m(pw, v, theta), strict=True):
            np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-12)
        q = [rng.uniform(0, 9), rng.uniform(-2, 2), rng.uniform(-1.4, 1.4), pw[3]]
        tau, dist, k = rng.normal(0, 3, 2), rng.normal(0, 1, 2), [rng.uniform(-0.3, 0.3)]
        for a, b in zip(new_p(q, v, tau, dist, k, theta), old_p(q, v, tau, dist, k, theta),
                        strict=True):
            np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_rigid_motion_invariance_and_skew_symmetry(name):
    veh = vehicle(name)
    dyn = veh.dynamics
    M, C, _, B = lagrange.reduced_dynamics(dyn)
    S = sp.Matrix(dyn.kinematic_map)
    p_dot = S * sp.Matrix([v1, v2])
    M_p = sp.Matrix(lagrange.configuration_mass_matrix(dyn))
    S_dot = sp.zeros(*S.shape)
    for pi, pi_dot in zip(dyn.world, p_dot, strict=True):
        S_dot += sp.diff(S, pi) * pi_dot
    raw_M = S.T * M_p * S
    raw_C = S.T * (M_p * S_dot + lagrange.christoffel_matrix(M_p, dyn.world, p_dot) * S)
    rates = dict(zip(dyn.world, p_dot, strict=True))
    M_dot = sum((sp.diff(sp.Matrix(M), x) * rates[x] for x in veh.q[3:]), sp.zeros(2, 2))
    skew = M_dot - 2 * sp.Matrix(C)
    syms = sorted((raw_M.free_symbols | raw_C.free_symbols | skew.free_symbols), key=str)
    f = sp.lambdify(syms, [raw_M, raw_C, sp.Matrix(M), sp.Matrix(C), skew], "numpy")
    rng = np.random.default_rng(2)
    for _ in range(30):
        pt = _shape_and_params(veh, rng)
        pt.update({x: rng.uniform(-4, 4) for x in dyn.frame})
        rm, rc, m, c, sk = (np.array(a, dtype=float) for a in f(*[pt[x] for x in syms]))
        np.testing.assert_allclose(rm, m, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(rc, c, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(sk, -sk.T, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(m) > 0)


@pytest.mark.parametrize("name", NAMES)
def test_path_fields_are_the_world_kinematics(name):
    veh = vehicle(name)
    heading = sp.Symbol("path_heading", real=True)
    world = lagrange.path_rates_from_world(veh, heading)
    u1, u2 = v1 / veh.psi[0], v2 / veh.psi[1]
    declared = veh.true_fields() * u1 + sp.Matrix(veh.steer) * u2
    k0 = curvature_symbols(0)[0]
    diff = (world - declared).subs(curv, k0)
    syms = sorted(diff.free_symbols, key=str)
    f = sp.lambdify(syms, diff, "numpy")
    rng = np.random.default_rng(3)
    for _ in range(40):
        pt = _shape_and_params(veh, rng)
        pt.update({x: rng.uniform(-1.4, 1.4) for x in veh.q[2:]})
        pt.update({veh.q[0]: rng.uniform(0, 9), veh.q[1]: rng.uniform(-1, 1),
                   k0: rng.uniform(-0.5, 0.5), heading: rng.uniform(-3, 3)})
        assert np.max(np.abs(np.array(f(*[pt[x] for x in syms]), dtype=float))) < 1e-12


def _norm_margins(veh, scale: float = 1.0):
    """(f_M - ||M||, f_C - ||C||, f_G - ||G||) as a numpy function of a point; the bounds
    multiplied by ``scale`` (< 1: the negative control, bounds that are too small)."""
    M, C, G, _ = lagrange.reduced_dynamics(veh.dynamics)
    b = veh.dynamics.bounds
    exprs = [sp.Matrix(M), sp.Matrix(C), sp.Matrix(G), b.f_M, b.f_C, b.f_G]
    syms = sorted(set().union(*[sp.sympify(e).free_symbols for e in exprs]), key=str)
    f = sp.lambdify(syms, exprs, "numpy")

    def margins(pt):
        m, c, g, fm, fc, fg = f(*[pt[x] for x in syms])
        return np.array([scale * fm - np.linalg.norm(np.array(m, float), 2),
                         scale * fc - np.linalg.norm(np.array(c, float), 2),
                         scale * fg - np.linalg.norm(np.array(g, float))])

    return margins


def worst_margins(veh, scale: float = 1.0, n: int = 150, seed: int = 4) -> np.ndarray:
    """The least margin of each bound found: random states, then a local search
    (Nelder-Mead over the shape, v, the world coordinates and the plant parameters,
    clipped into the bounds' box) from the three tightest states of each bound."""
    margins = _norm_margins(veh, scale)
    box = _box(veh)
    rng = np.random.default_rng(seed)
    points = []
    for _ in range(n):
        pt = _shape_and_params(veh, rng)
        pt.update({x: rng.uniform(-4, 4) for x in veh.dynamics.world if x not in veh.q})
        slope = [hi for p, _, hi in box if p == veh.dynamics.slope]
        if slope and rng.uniform() < 0.5:  # the slope at its bound half of the time
            pt[veh.dynamics.slope] = _value(slope[0], pt) * rng.choice([-1, 1])
        points.append(pt)
    values = np.array([margins(pt) for pt in points])
    worst = values.min(axis=0)
    free = [*veh.q[3:], v1, v2, *(x for x in veh.dynamics.world if x not in veh.q),
            *(p for p, _, _ in box)]
    for j in range(3):
        for idx in np.argsort(values[:, j])[:3]:
            base = points[idx]

            def objective(x, base=base, j=j):
                pt = {**base, **dict(zip(free, x, strict=True))}
                for s in veh.q[3:]:
                    pt[s] = float(np.clip(pt[s], -1.5, 1.5))
                for p, lo, hi in box:
                    pt[p] = float(np.clip(pt[p], max(_value(lo, pt), 1e-6), _value(hi, pt)))
                return margins(pt)[j]

            res = scipy.optimize.minimize(objective, [base[x] for x in free],
                                          method="Nelder-Mead",
                                          options={"maxiter": 300, "xatol": 1e-9})
            worst[j] = min(worst[j], res.fun)
    return worst


@pytest.mark.parametrize("name", NAMES)
def test_bounds_hold_adversarially(name):
    assert np.all(worst_margins(vehicle(name)) >= -1e-9)


@pytest.mark.parametrize("name", ["front_drive_car", "diff_drive", "car_trailer"])
def test_the_search_finds_bounds_that_are_too_small(name):
    """Negative control: 0.7 f_M, 0.7 f_C, 0.7 f_G are each found violated."""
    assert np.all(worst_margins(vehicle(name), scale=0.7, n=60) < 0)


def test_too_few_input_gains_are_refused():
    dd = vehicle("diff_drive")
    one = dataclasses.replace(dd, input_gains=dd.input_gains[:1])
    with pytest.raises(ValueError, match=r"leaves \['W', 'r'\] in B0"):
        lagrange.known_input_matrix(one)
