"""The runtime's true robot (runtime/sim/plant.py): parameters and the compiled plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime import Backend
from runtime.sim.plant import THETA_PLANT, FunctionKernel, Plant, RobotParams


def test_theta_plant_order_matches_the_derivation():
    plant = pytest.importorskip("derive.plant")
    assert plant.THETA_PLANT_NAMES == THETA_PLANT
    assert RobotParams.paper().as_vector().tolist() == plant.PlantParameters.paper_section_v(
    ).as_vector()


def test_paper_robot():
    r = RobotParams.paper()
    assert (r.m, r.I, r.l, r.r, r.I_s, r.slope) == (1.0, 1.0, 1.3, 0.4, 0.05, 0.0)


@pytest.mark.parametrize("field, value", [
    ("m", 0.0), ("m", -1.0), ("I", math.nan), ("l", math.inf), ("r", 0.0), ("I_s", 0.0),
    ("slope", math.pi / 2), ("m", "1"), ("l", True)])
def test_robot_params_rejected(field, value):
    kwargs = dict(m=1.0, I=1.0, l=1.3, r=0.4)
    kwargs[field] = value
    with pytest.raises(ValueError, match=field):
        RobotParams(**kwargs)


@pytest.fixture(scope="module")
def plants():
    robot = RobotParams(m=1.3, I=0.8, l=1.2, r=0.35, I_s=0.07, slope=0.1)
    return Plant(robot, backend=Backend.COMPILED), Plant(robot, backend=Backend.CASADI)


def test_compiled_plant_equals_serialized_functions(plants):
    """The compiled C and the deserialized SX functions agree at random states."""
    compiled, sx = plants
    assert compiled.backend is Backend.COMPILED and sx.backend is Backend.CASADI
    rng = np.random.default_rng(7)
    for _ in range(50):
        x = [*rng.uniform(-5, 5, 2), rng.uniform(-3, 3), rng.uniform(-1.4, 1.4),
             *rng.uniform(-3, 3, 2)]
        tau, dist = rng.uniform(-5, 5, 2), rng.uniform(-1, 1, 2)
        np.testing.assert_allclose(compiled.world(x, tau, dist), sx.world(x, tau, dist),
                                   rtol=1e-13, atol=1e-13)
        for a, b in zip(compiled.matrices(x[:4], x[4:]), sx.matrices(x[:4], x[4:]),
                        strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13)


def test_world_and_path_models_agree():
    """plant_path's (v1_dot, v2_dot) equal plant_world's on flat ground; the path
    kinematics are (1)."""
    p = Plant(RobotParams.paper())
    rng = np.random.default_rng(3)
    for _ in range(20):
        beta, v, tau = rng.uniform(-1.2, 1.2), rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2)
        s, d, theta, curv = rng.uniform(0, 10), rng.uniform(-1, 1), rng.uniform(-1, 1), 0.2
        xdot = p.world([0.0, 0.0, 0.3, beta, *v], tau)
        qdot, vdot = p.path([s, d, theta, beta], v, tau, curv)
        np.testing.assert_allclose(vdot, xdot[4:], rtol=1e-13, atol=1e-13)
        sdot = v[0] * math.cos(theta) / (1 - curv * d)
        np.testing.assert_allclose(qdot, [sdot, v[0] * math.sin(theta),
                                          v[0] * math.tan(beta) / 1.3 - curv * sdot, v[1]],
                                   rtol=1e-13, atol=1e-13)


def test_matrices_property_1_and_input_map():
    p = Plant(RobotParams.paper())
    M, C, G, B = p.matrices((0.0, 0.0, 0.2, 0.4), (1.0, 0.7))
    np.testing.assert_allclose(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    np.testing.assert_allclose(B, np.diag([1 / (0.4 * math.cos(0.4)), 1.0]))
    np.testing.assert_array_equal(G, [0.0, 0.0])
    assert p.kinetic_energy(0.4, (1.0, 0.7)) > 0


def test_path_model_refuses_a_slope():
    p = Plant(RobotParams(m=1, I=1, l=1.3, r=0.4, slope=0.1))
    with pytest.raises(ValueError, match="slope"):
        p.path([0, 0, 0, 0], [1, 0], [0, 0], 0.2)


def test_kernel_binds_given_arrays():
    p = Plant(RobotParams.paper())
    tau = np.array([1.0, 0.5])
    k = p.kernel("plant_world", bind={"tau": tau})
    assert isinstance(k, FunctionKernel) and k["tau"] is tau
    k["x"][:] = (0, 0, 0, 0.1, 1.0, 0.0)
    k.run()
    first = k["xdot"].copy()
    tau[0] = 2.0  # the kernel reads the bound array in place
    k.run()
    assert k["xdot"][4] > first[4]
    with pytest.raises(ValueError, match="contiguous float64"):
        p.kernel("plant_world", bind={"tau": np.zeros(3)})
    with pytest.raises(ValueError):
        k["theta_plant"][0] = 5.0  # the true parameters are read-only
