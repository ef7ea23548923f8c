"""Per vehicle: the design's identities at seeded random states, in 50-digit arithmetic.

* Steps 1..n (the nominal identity): with the true parameters and no disturbance,
  dV/dt along the kinematic model with u1 = v1*, u2 = the steering law equals its
  target (-sum k_i z_i^2 v1* + z_n Pi + the estimate terms the update law takes);
* Step 4: Lambda cancels the u~ cross terms of dV_n/dt up to exactly the term
  R_b = sum_j (b_j - bhat_j) u~1 L_g3_j V_n that the damping dominates, and the
  update law's regressor xi_i is the coefficient of (c_i - chat_i) in
  u~' (B1 - B1_hat) tau;
* the steering input's coefficient in the last error's rate has no zero in the
  domain (the steering law is defined everywhere there).

The brief asks for 1e-12; 1e-35 is asserted (a wrong term shows far above it).
"""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
import sympy as sp

from derive.pipeline.numeric import (
    DPS,
    mp_function,
    nominal_identity,
    random_points,
    rel_diff,
    steering_rate_check,
)
from derive.pipeline.symbols import curvature_symbols, substitute_curvature, v1r
from derive.vehicles import VEHICLES

AGREE = 1e-35
NAMES = list(VEHICLES)
#: Chain lengths the issue asks for.
CHAIN = {"front_drive_car": 3, "rear_drive_car": 3, "diff_drive": 2, "car_trailer": 4}


@pytest.mark.parametrize("name", NAMES)
def test_chain_length(vehicle_chain, name):
    chain = vehicle_chain(name)
    assert chain.n == CHAIN[name] == len(chain.alpha)
    assert len(chain.z) == chain.vehicle.chain_length


@pytest.mark.parametrize("name", NAMES)
def test_nominal_identity(vehicle_chain, name):
    assert nominal_identity(vehicle_chain(name), n=3) < AGREE


@pytest.mark.parametrize("name", NAMES)
def test_lambda_cancels_the_cross_terms_up_to_R_b(vehicle_chain, vehicle_law, name):
    chain, law = vehicle_chain(name), vehicle_law(name)
    veh, order = chain.vehicle, chain.vehicle.curvature_order
    params = veh.drift_parameters
    ut1, ut2 = sp.symbols("ut1 ut2", real=True)
    V = chain.V() + sp.Add(*[(p.estimate - p.symbol) ** 2 / (2 * p.gain) for p in params])
    fields = sp.Matrix(veh.drift)
    for p in params:
        fields += p.symbol * sp.Matrix(p.field)
    qdot = fields * (v1r + ut1) + sp.Matrix(veh.steer) * (chain.steering_law + ut2)
    dV = sp.Add(*[sp.diff(V, x) * e for x, e in zip(veh.q, qdot, strict=True) if e != 0])
    dV += sp.Add(*[sp.diff(V, p.estimate) * p.rate for p in params])
    R_b = sp.Add(*[(p.symbol - p.estimate) * ut1 * law.LgV[p] for p in params])
    lhs = dV - chain.dV_claimed + ut1 * law.Lambda_derived[0] + ut2 * law.Lambda_derived[1]
    f_lhs, f_rhs = mp_function(lhs, order), mp_function(R_b, order)
    rng = np.random.default_rng(5)
    with mpmath.workdps(DPS):
        for pt in random_points(chain, 6, 3):
            pt.update({ut1: rng.normal(0, 1), ut2: rng.normal(0, 1)})
            assert rel_diff(f_lhs(pt), f_rhs(pt)) < AGREE


@pytest.mark.parametrize("name", NAMES)
def test_gain_regressor_is_the_coefficient_of_the_gain_error(vehicle_chain, vehicle_law, name):
    from derive.pipeline.lagrange import input_matrix

    chain, law = vehicle_chain(name), vehicle_law(name)
    veh, order = chain.vehicle, chain.vehicle.curvature_order
    T = sp.symbols("T1 T2", real=True)
    swap = {law.tau[0]: T[0], law.tau[1]: T[1]}
    tau = sp.Matrix(T)
    lhs = (law.u_tilde.T * (law.B1 - law.B1_hat) * tau)[0]
    rhs = sp.Add(*[(g.symbol - g.estimate) * law.xi[g].xreplace(swap) for g in veh.input_gains])
    assert all(not (law.xi[g].xreplace(swap)).has(law.tau[0]) for g in veh.input_gains)
    # B1 is Psi' B of the derived plant with the gains at their plant values.
    B_plant = sp.Matrix(input_matrix(veh.dynamics))
    plant = law.B1.subs({g.symbol: g.plant_value for g in veh.input_gains}) - law.Psi.T * B_plant
    f_lhs, f_rhs = mp_function(lhs, order), mp_function(rhs, order)
    f_plant = mp_function(list(plant), order)
    rng = np.random.default_rng(6)
    with mpmath.workdps(DPS):
        for pt in random_points(chain, 7, 4):
            pt.update({T[0]: rng.normal(0, 5), T[1]: rng.normal(0, 5)})
            for p in veh.dynamics.parameters:
                pt.setdefault(p, rng.uniform(0.2, 2.0))
            for g in veh.input_gains:  # the plant's parameters consistent with c_i
                pt[g.symbol] = float(g.plant_value.subs(pt))
            assert rel_diff(f_lhs(pt), f_rhs(pt)) < AGREE
            assert all(abs(x) < AGREE for x in f_plant(pt))


@pytest.mark.parametrize("name", NAMES)
def test_steering_coefficient_has_no_zero_in_the_domain(vehicle_chain, name):
    """L_g2 z_{n+1} keeps one sign over the domain, so the steering law is defined there.

    For the car it is bhat h'(d) (1 - curv d)^2 sec^3(theta) sec^2(beta)."""
    chain = vehicle_chain(name)
    veh = chain.vehicle
    order = veh.curvature_order
    expr = substitute_curvature(chain.steer_coeff, order)
    syms = sorted(expr.free_symbols, key=str)
    f = sp.lambdify(syms, expr, "numpy")
    pts = list(random_points(chain, 9, 2000, margin=0.999))
    values = f(*[np.array([float(pt[x]) for pt in pts]) for x in syms])
    assert np.all(np.isfinite(values))
    assert np.all(values > 0) or np.all(values < 0)
    assert {veh.q[1], veh.q[2], curvature_symbols(order)[0]} <= set(syms)


def test_the_pipeline_refuses_what_it_does_not_take():
    """A wrong chain length either way, and an unknown entering an intermediate step
    (the trailer's length, which appears in theta_trailer_dot: step 2)."""
    import dataclasses

    from derive.pipeline.chain import derive_chain
    from derive.pipeline.symbols import curv, d
    from derive.pipeline.vehicle import DriftParameter
    from derive.vehicles import vehicle

    car = vehicle("front_drive_car")
    with pytest.raises(ValueError, match="u2 does not appear in dz3/dt"):
        derive_chain(dataclasses.replace(car, chain_length=2))
    dd = vehicle("diff_drive")
    with pytest.raises(ValueError, match="chain_length=3; allowed 1..2"):
        dataclasses.replace(dd, chain_length=3)
    tr = vehicle("car_trailer")
    theta_t, psi = tr.q[2], tr.q[3]
    k, ct = 1 - curv * d, sp.cos(theta_t)
    beta_L = DriftParameter(
        symbol=sp.Symbol("e", positive=True),
        field=sp.Matrix([0, 0, k * sp.tan(psi) / ct, -k * sp.tan(psi) / ct, 0]),
        estimate=sp.Symbol("ehat", real=True), gain=sp.Symbol("gamma_e", positive=True),
        center=sp.Symbol("e0", positive=True), lower=sp.Integer(1) / 3, upper=sp.Integer(2),
        plant_value=1 / sp.Symbol("L_trailer", positive=True), meaning="1/L_trailer")
    unknown_L = dataclasses.replace(
        tr, drift=sp.Matrix([1, k * sp.tan(theta_t), -curv, 0, 0]),
        drift_parameters=(*tr.drift_parameters, beta_L), known_constants=())
    with pytest.raises(ValueError, match="an estimate enters z4, an intermediate error"):
        derive_chain(unknown_L)


def test_two_drift_parameters():
    """The p > 1 path of the pipeline (no vehicle here has two kinematic unknowns): the
    car with its b = 1/l written as two independent unknowns b1 + b2 on the same
    field. Two tuning functions, two robust terms, two R_b dampings and 2^2 vertices
    in chi's AD bound; the identities hold and the compiled law is finite."""
    import dataclasses

    from derive.pipeline.assemble import build_vehicle_controller
    from derive.pipeline.chain import derive_chain
    from derive.pipeline.dynamic import derive_dynamic_law
    from derive.pipeline.numeric import controller_inputs
    from derive.vehicles import vehicle

    car = vehicle("front_drive_car")
    b = car.drift_parameters[0]
    l = sp.Symbol("l", positive=True)

    def half(i):
        return dataclasses.replace(
            b, symbol=sp.Symbol(f"b{i}", positive=True), estimate=sp.Symbol(f"b{i}hat", real=True),
            gain=sp.Symbol(f"gamma1{i}", positive=True), center=sp.Symbol(f"b{i}0", positive=True),
            lower=b.lower / 2, upper=b.upper / 2, plant_value=1 / (2 * l))

    two = dataclasses.replace(car, name="car_two_b", drift_parameters=(half(1), half(2)))
    chain = derive_chain(two)
    assert set(chain.final_zeta) == set(two.drift_parameters) and chain.Pi.has(sp.tanh)
    assert nominal_identity(chain, n=2) < AGREE
    law = derive_dynamic_law(chain)
    assert all(law.LgV[p] != 0 for p in two.drift_parameters)
    build = build_vehicle_controller(two)
    assert [b for b, _ in build.inputs if b == "est"] and "damping_b1_b2" in build.diag_names
    assert "zeta2_b1" in build.diag_names and "zeta2_b2" in build.diag_names
    for pt in random_points(chain, 8, 4):
        outs = build.controller(*controller_inputs(build, pt))
        assert all(np.all(np.isfinite(np.array(o))) for o in outs)
    for bound, inside, corner in steering_rate_check(build, n=3):
        assert max(inside, corner) <= bound * (1 + 1e-5) + 1e-6
        assert corner == pytest.approx(bound, rel=1e-4, abs=1e-6)
