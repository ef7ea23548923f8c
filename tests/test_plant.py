"""Numeric checks of the derived plant (derive/plant.py) at seeded random points."""

from __future__ import annotations

import math

import casadi
import numpy as np
import pytest
import sympy

from derive import plant

RNG_SEED = 20240611
N_POINTS = 50


@pytest.fixture(scope="module")
def functions() -> dict[str, casadi.Function]:
    return {f.name(): f for f in plant.plant_functions()}


def random_theta(rng: np.random.Generator, slope: float = 0.0) -> np.ndarray:
    """Plant parameters (m, I, I_s, l, r, slope) spread around Section V's values."""
    return np.array([rng.uniform(0.5, 3.0), rng.uniform(0.3, 3.0), rng.uniform(0.01, 0.2),
                     rng.uniform(0.8, 1.4), rng.uniform(0.2, 0.6), slope])


def random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """World configuration with |beta| < pi/2 (Remark 1) and velocities."""
    p = np.array([rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-math.pi, math.pi),
                  rng.uniform(-1.4, 1.4)])
    return p, rng.uniform(-3, 3, size=2)


def rk4_accumulator(f: casadi.Function, n_state: int, n_param: int, dt: float,
                    n_steps: int) -> casadi.Function:
    """``n_steps`` fixed-step RK4 steps of ``x_dot = f(x, u)`` as one CasADi call."""
    x = casadi.SX.sym("x", n_state)
    u = casadi.SX.sym("u", n_param)
    k1 = f(x, u)
    k2 = f(x + dt / 2 * k1, u)
    k3 = f(x + dt / 2 * k2, u)
    k4 = f(x + dt * k3, u)
    step = casadi.Function("step", [x, u], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    return step.mapaccum("rollout", n_steps, [0], [0])


def world_rhs(functions) -> casadi.Function:
    """World plant with a packed parameter vector u = (tau, tau_dist, theta_plant)."""
    x = casadi.SX.sym("x", 6)
    u = casadi.SX.sym("u", 10)
    return casadi.Function("f", [x, u], [functions["plant_world"](x, u[0:2], u[2:4], u[4:10])])


def path_rhs(functions) -> casadi.Function:
    """Path plant with state (q, v) and u = (tau, tau_dist, curv, theta_plant)."""
    z = casadi.SX.sym("z", 6)
    u = casadi.SX.sym("u", 11)
    qdot, vdot = functions["plant_path"](z[0:4], z[4:6], u[0:2], u[2:4], u[4], u[5:11])
    return casadi.Function("f", [z, u], [casadi.vertcat(qdot, vdot)])


def test_signatures(functions):
    expected = {
        "plant_world": (["x", "tau", "tau_dist", "theta_plant"], [6, 2, 2, 6], ["xdot"], [6]),
        "plant_path": (["q", "v", "tau", "tau_dist", "curv", "theta_plant"],
                       [4, 2, 2, 2, 1, 6], ["qdot", "vdot"], [4, 2]),
        "plant_matrices": (["q_world", "v", "theta_plant"], [4, 2, 6],
                           ["M", "C", "G", "B"], [4, 4, 2, 4]),
    }
    for name, (names_in, sizes_in, names_out, sizes_out) in expected.items():
        f = functions[name]
        assert f.name_in() == names_in
        assert [f.numel_in(i) for i in range(f.n_in())] == sizes_in
        assert f.name_out() == names_out
        assert [f.numel_out(i) for i in range(f.n_out())] == sizes_out


def test_mass_matrix_is_derived_from_kinetic_energy():
    sym = plant.plant_symbols()
    M_p = plant.configuration_mass_matrix(sym)
    expected = sympy.Matrix([[sym.m, 0, 0, 0], [0, sym.m, 0, 0],
                             [0, 0, sym.I + sym.I_s, sym.I_s], [0, 0, sym.I_s, sym.I_s]])
    assert sympy.simplify(M_p - expected) == sympy.zeros(4, 4)


def test_property1_skew_symmetry_symbolic_mdot():
    """Property 1 with M_dot = sum_i dM/dp_i p_dot_i (only dM/dbeta * beta_dot is nonzero)."""
    dyn = plant.reduced_dynamics()
    sym = dyn.symbols
    p_dot = dyn.S * sympy.Matrix(sym.v)
    M_dot = sympy.zeros(2, 2)
    for pi, pi_dot in zip(sym.p, p_dot, strict=True):
        M_dot += sympy.diff(dyn.M, pi) * pi_dot
    assert sympy.simplify(M_dot - sympy.diff(dyn.M, sym.beta) * sym.v2) == sympy.zeros(2, 2)
    K = M_dot - 2 * dyn.C
    args = [*sym.p, *sym.v, *sym.theta_plant]
    skew_sum = sympy.lambdify(args, K + K.T, "numpy")
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(N_POINTS):
        p, v = random_state(rng)
        value = np.asarray(skew_sum(*p, *v, *random_theta(rng)), dtype=float)
        assert np.max(np.abs(value)) < 1e-12


def test_property1_skew_symmetry_numeric_mdot(functions):
    """Property 1 with M_dot by CasADi AD of the emitted M along p_dot = S v."""
    q = casadi.SX.sym("q", 4)
    v = casadi.SX.sym("v", 2)
    th = casadi.SX.sym("th", 6)
    M, C, _, _ = functions["plant_matrices"](q, v, th)
    p_dot = functions["plant_world"](casadi.vertcat(q, v), 0, 0, th)[0:4]
    M_dot = casadi.reshape(casadi.jtimes(casadi.vec(M), q, p_dot), 2, 2)
    skew_sum = casadi.Function("skew", [q, v, th], [M_dot - 2 * C + (M_dot - 2 * C).T])
    rng = np.random.default_rng(RNG_SEED + 1)
    for _ in range(N_POINTS):
        p, v_val = random_state(rng)
        value = np.array(skew_sum(p, v_val, random_theta(rng)))
        assert np.max(np.abs(value)) < 1e-12


def test_mass_matrix_symmetric_positive_definite(functions):
    rng = np.random.default_rng(RNG_SEED + 2)
    for _ in range(N_POINTS):
        p, v = random_state(rng)
        p[3] = rng.uniform(-1.0, 1.0) * (math.pi / 2 - 1e-3)
        M = np.array(functions["plant_matrices"](p, v, random_theta(rng))[0])
        assert np.array_equal(M, M.T)
        assert np.min(np.linalg.eigvalsh(M)) > 0.0


def test_input_matrix_equals_papers():
    """B derived from the virtual power equals the paper's diag[1/(r cos q4), 1]."""
    dyn = plant.reduced_dynamics()
    sym = dyn.symbols
    paper_B = sympy.diag(1 / (sym.r * sympy.cos(sym.beta)), 1)
    assert sympy.simplify(dyn.B - paper_B) == sympy.zeros(2, 2)


def test_input_matrix_numeric(functions):
    rng = np.random.default_rng(RNG_SEED + 3)
    for _ in range(N_POINTS):
        p, v = random_state(rng)
        th = random_theta(rng)
        B = np.array(functions["plant_matrices"](p, v, th)[3])
        np.testing.assert_allclose(B, np.diag([1 / (th[4] * math.cos(p[3])), 1.0]),
                                   rtol=1e-14, atol=0)


def test_power_identity(functions):
    """v^T B tau = tau1 * (front wheel rolling speed) / r + tau2 * v2.

    The rolling speed is the velocity of F along the wheel, computed here from
    the geometry F = P + l (cos psi, sin psi) and the emitted p_dot.
    """
    rng = np.random.default_rng(RNG_SEED + 4)
    for _ in range(N_POINTS):
        p, v = random_state(rng)
        th = random_theta(rng)
        tau = rng.uniform(-5, 5, size=2)
        x_dot = np.array(functions["plant_world"](np.r_[p, v], tau, [0, 0], th)).ravel()
        _, _, psi, beta = p
        l, r = th[3], th[4]
        v_front = x_dot[0:2] + l * x_dot[2] * np.array([-math.sin(psi), math.cos(psi)])
        rolling = v_front @ np.array([math.cos(psi + beta), math.sin(psi + beta)])
        lateral = v_front @ np.array([-math.sin(psi + beta), math.cos(psi + beta)])
        B = np.array(functions["plant_matrices"](p, v, th)[3])
        assert abs(lateral) < 1e-12 * (1 + abs(rolling))  # no side slip at F
        assert v @ B @ tau == pytest.approx(tau[0] * rolling / r + tau[1] * v[1], rel=1e-12)


def test_matches_constrained_lagrangian(functions):
    """Independent check: 4-DOF Lagrange equations with multipliers for both no-slip
    constraints, forces from Newton's law at F, give p_ddot = S v_dot + S_dot v."""
    rng = np.random.default_rng(RNG_SEED + 5)
    for _ in range(N_POINTS):
        p, v = random_state(rng)
        th = random_theta(rng, slope=rng.uniform(-0.3, 0.3))
        m, I, I_s, l, r, slope = th
        tau, tau_dist = rng.uniform(-5, 5, size=2), np.zeros(2)
        x, y, psi, beta = p
        M_p = np.array([[m, 0, 0, 0], [0, m, 0, 0], [0, 0, I + I_s, I_s], [0, 0, I_s, I_s]])
        xd = np.array(functions["plant_world"](np.r_[p, v], tau, tau_dist, th)).ravel()
        p_dot, v_dot = xd[0:4], xd[4:6]
        # A(p) p_dot = 0: rear and front wheels do not slip sideways.
        A = np.array([[-math.sin(psi), math.cos(psi), 0, 0],
                      [-math.sin(psi + beta), math.cos(psi + beta), l * math.cos(beta), 0]])
        A_dot = np.array([
            [-math.cos(psi) * p_dot[2], -math.sin(psi) * p_dot[2], 0, 0],
            [-math.cos(psi + beta) * (p_dot[2] + p_dot[3]),
             -math.sin(psi + beta) * (p_dot[2] + p_dot[3]), -l * math.sin(beta) * p_dot[3], 0],
        ])
        wheel = np.array([math.cos(psi + beta), math.sin(psi + beta)])
        J_F = np.array([[1, 0, -l * math.sin(psi), 0], [0, 1, l * math.cos(psi), 0]])
        Q = J_F.T @ (tau[0] / r * wheel) + np.array([0, 0, 0, tau[1]])
        Q -= np.array([m * 9.81 * math.sin(slope), 0, 0, 0])
        kkt = np.block([[M_p, A.T], [A, np.zeros((2, 2))]])
        p_ddot = np.linalg.solve(kkt, np.r_[Q, -A_dot @ p_dot])[0:4]
        # p_ddot from the reduced model: d/dt (S v) = S v_dot + S_dot v.
        S = np.array([[math.cos(psi), 0], [math.sin(psi), 0], [math.tan(beta) / l, 0], [0, 1]])
        S_dot = np.array([[-math.sin(psi) * p_dot[2], 0], [math.cos(psi) * p_dot[2], 0],
                          [p_dot[3] / (l * math.cos(beta) ** 2), 0], [0, 0]])
        np.testing.assert_allclose(S @ v_dot + S_dot @ v, p_ddot, rtol=1e-10, atol=1e-10)


def test_gravity_only_with_slope(functions):
    rng = np.random.default_rng(RNG_SEED + 6)
    p, v = random_state(rng)
    th = random_theta(rng)
    assert np.all(np.array(functions["plant_matrices"](p, v, th)[2]) == 0.0)
    th[5] = 0.2
    G = np.array(functions["plant_matrices"](p, v, th)[2]).ravel()
    np.testing.assert_allclose(G, [th[0] * 9.81 * math.sin(0.2) * math.cos(p[2]), 0.0])


def test_energy_conserved_without_inputs(functions):
    """tau = 0, tau_dist = 0, slope = 0: 1/2 v^T M v is constant (constraint forces do
    no work).  RK4 at dt = 1e-4 has a truncation error ~1e-16 per second here, so the
    1e-8 bound leaves room for rounding only."""
    th = plant.PlantParameters.paper_section_v().as_vector()
    x0 = np.array([0.0, 0.0, 0.3, 0.1, 2.0, 0.5])
    n_steps, dt = 10_000, 1e-4
    rollout = rk4_accumulator(world_rhs(functions), 6, 10, dt, n_steps)
    xs = np.array(rollout(x0, np.r_[0, 0, 0, 0, th]))
    xs = np.column_stack([x0, xs])
    energy_fn = functions["plant_matrices"]
    energy = [0.5 * xs[4:6, k] @ np.array(energy_fn(xs[0:4, k], xs[4:6, k], th)[0])
              @ xs[4:6, k] for k in range(0, n_steps + 1, 100)]
    # Not trivial: the steering turns and energy moves between v1 and v2.
    assert abs(xs[3, -1] - x0[3]) > 0.2 and abs(xs[4, -1] - x0[4]) > 1e-3
    drift = np.max(np.abs(np.array(energy) / energy[0] - 1.0))
    assert drift < 1e-8


def _world_from_circle(z: np.ndarray, radius: float) -> np.ndarray:
    """Path state (s, d, theta, beta, v1, v2) on the ccw circle about the origin
    (s = 0 at (radius, 0), d > 0 towards the centre) -> world state."""
    s, d, theta, beta, v1, v2 = z
    angle = s / radius
    rho = radius - d
    return np.array([rho * math.cos(angle), rho * math.sin(angle),
                     angle + math.pi / 2 + theta, beta, v1, v2])


def _circle_from_world(x: np.ndarray, radius: float, s_ref: float) -> np.ndarray:
    angle = math.atan2(x[1], x[0])
    angle += 2 * math.pi * round((s_ref / radius - angle) / (2 * math.pi))
    theta = (x[2] - angle - math.pi / 2 + math.pi) % (2 * math.pi) - math.pi
    return np.array([radius * angle, radius - math.hypot(x[0], x[1]), theta, *x[3:6]])


@pytest.mark.parametrize("path", ["straight", "circle"])
def test_world_and_path_frames_agree(functions, path):
    """Same robot, same inputs, integrated in both frames: d, theta, v agree.  Both use
    RK4 at dt = 1e-3 (global error ~1e-12 here), so 1e-8 is far above discretisation."""
    th = plant.PlantParameters.paper_section_v().as_vector()
    tau, tau_dist = [0.8, 0.01], [-0.1, 0.002]
    z0 = np.array([0.0, 1.0, -0.7328, -0.041, 1.5, 0.2])  # Section V's q(0), moving
    radius = 5.0
    if path == "straight":
        curv = 0.0
        x0 = np.array([z0[0], z0[1], z0[2], *z0[3:6]])
    else:
        curv = 1 / radius
        x0 = _world_from_circle(z0, radius)
    n_steps, dt = 2000, 1e-3
    xs = np.array(rk4_accumulator(world_rhs(functions), 6, 10, dt, n_steps)(
        x0, np.r_[tau, tau_dist, th]))
    zs = np.array(rk4_accumulator(path_rhs(functions), 6, 11, dt, n_steps)(
        z0, np.r_[tau, tau_dist, curv, th]))
    for k in range(199, n_steps, 200):
        z = zs[:, k]
        if path == "straight":
            z_world = np.array([xs[0, k], xs[1, k], xs[2, k], *xs[3:6, k]])
        else:
            z_world = _circle_from_world(xs[:, k], radius, z[0])
        np.testing.assert_allclose(z_world, z, rtol=0, atol=1e-8)
    assert abs(zs[0, -1]) > 3.0  # travelled a good part of the circle


def test_path_plant_rejects_slope(functions):
    th = plant.PlantParameters.paper_section_v().as_vector()
    th[5] = 0.1
    _, vdot = functions["plant_path"]([0, 1, 0, 0], [1, 0], [1, 0], [0, 0], 0.2, th)
    assert np.all(np.isnan(np.array(vdot)))


def test_undeclared_symbol_rejected():
    a, b = sympy.symbols("a b")
    with pytest.raises(ValueError, match="undeclared"):
        plant._to_casadi("f", [("a", [a])], [("y", sympy.Matrix([a + b]))])


@pytest.mark.parametrize("field,value", [("m", 0.0), ("I", -1.0), ("l", math.nan),
                                         ("r", math.inf), ("I_s", 0.0), ("slope", 2.0)])
def test_parameters_validated(field, value):
    kwargs = {"m": 1.0, "I": 1.0, "l": 1.3, "r": 0.4, field: value}
    with pytest.raises(ValueError, match=field):
        plant.PlantParameters(**kwargs)


def test_paper_parameters():
    params = plant.PlantParameters.paper_section_v()
    assert params.as_vector() == [1.0, 1.0, 0.05, 1.3, 0.4, 0.0]
