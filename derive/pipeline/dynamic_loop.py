"""The dynamic closed loop of a derived law: the compiled torque law on the derived plant.

State (q, v, estimates): q_dot, v_dot from ``derive.pipeline.lagrange.plant_path``
(the vehicle's plant with its true parameters), the torque and the estimates'
rates from the compiled law (``derive.pipeline.assemble``), continuous time
(Ts = 0), on a circle. Integrated by CVODES with the Jacobian by CasADi AD; the
update laws are in their sliding form, which is what a stiff integrator needs
(shared NOTES). A check that Step 4 closes the loop for every vehicle; the
runtime's simulator takes the vehicles over in phase B of issue 24.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from derive.pipeline.assemble import VehicleBuild
from derive.pipeline.lagrange import plant_path


@dataclass(frozen=True)
class DynamicRun:
    """States, velocities, estimates and torques on the output grid."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    est: np.ndarray
    tau: np.ndarray
    state_names: tuple[str, ...]


def circle_dynamic_run(build: VehicleBuild, p_values: Mapping[str, float],
                       plant_values: Mapping[str, float], q0: Sequence[float],
                       est0: Sequence[float], *, v1_ref: float, radius: float, t_end: float,
                       n_out: int = 2001, rtol: float = 1e-10, atol: float = 1e-12
                       ) -> DynamicRun:
    """Integrate the dynamic loop from rest (v = 0) on a circle of ``radius``."""
    veh = build.vehicle
    missing = [n for n in build.params if n not in p_values]
    missing += [str(x) for x in veh.dynamics.parameters if str(x) not in plant_values]
    if missing:
        raise ValueError(f"no value for {missing}")
    p = ca.DM([p_values[n] for n in build.params])
    theta = ca.DM([plant_values[str(x)] for x in veh.dynamics.parameters])
    plant = plant_path(veh)
    nq, ne = len(veh.q), len(veh.estimates)
    x = ca.SX.sym("x", nq + 2 + ne)
    q, v, est = x[:nq], x[nq:nq + 2], x[nq + 2:]
    path = ca.DM([1.0 / radius] + [0.0] * veh.curvature_order)
    tau, est_dot, _, _ = build.controller(q, v, est, ca.DM([v1_ref, 0.0]), path, p, 0.0)
    qdot, vdot = plant(q, v, tau, ca.DM.zeros(2), 1.0 / radius, theta)
    grid = np.linspace(0.0, t_end, n_out)
    integ = ca.integrator("loop", "cvodes", {"x": x, "ode": ca.vertcat(qdot, vdot, est_dot)},
                          0.0, grid, {"reltol": rtol, "abstol": atol, "max_num_steps": 10**6})
    x0 = ca.DM([*q0, 0.0, 0.0, *est0])
    X = np.array(integ(x0=x0)["xf"]).T
    if X.shape[0] == n_out - 1:  # older CasADi: the grid's first point is not returned
        X = np.vstack([np.array(x0).ravel(), X])
    torque = ca.Function("tau", [x], [tau]).map(X.shape[0])
    T = np.array(torque(X.T)).T
    return DynamicRun(t=grid, q=X[:, :nq], v=X[:, nq:nq + 2], est=X[:, nq + 2:], tau=T,
                      state_names=veh.state_names)
