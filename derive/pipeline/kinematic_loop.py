"""The kinematic closed loop of a derived law: the check that Steps 1..n steer the vehicle.

The vehicle's kinematic model with the true drift parameters, driven by the
virtual inputs as the law gives them (u1 = v1*, u2 = the steering law alpha_{n+2})
and the update law (10) of each drift estimate in its sliding form, on a circle
(curv = 1/radius, its s-derivatives 0). Integrated by CVODES (CasADi's
``integrator``) at tight tolerances: a check of the derivation, not the simulator
(``runtime/`` runs the dynamic loop; phase B of issue 24 adds the vehicles there).

Along this loop Step n gives dV/dt <= -mu1 V + mu2 with V = sum z_i^2 / 2 +
sum_j (bhat_j - b_j)^2 / (2 gamma_j), mu1 = min(2 min_i k_i v1*, delta1) and
mu2 = sum_j [delta1 (b_j - b0_j)^2 / (2 gamma_j) + 0.2785 delta2] (Polycarpou's
inequality for Pi and the leakage of (10)); :func:`lyapunov_envelope` is the
resulting bound V(0) e^{-mu1 t} + mu2/mu1 (1 - e^{-mu1 t}).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
import sympy as sp

from derive.pipeline.assemble import controller_params, input_blocks, symbol_table
from derive.pipeline.chain import Chain
from derive.pipeline.robust import sliding_projection_update
from derive.pipeline.symbols import delta1, delta2, v1r
from derive.sym2casadi import SympyToCasADi

RHO = 0.2785  # rho = exp(-(rho + 1)), Polycarpou's constant


@dataclass(frozen=True)
class KinematicRun:
    """A kinematic closed-loop run: states, estimates and V_n on the output grid."""

    t: np.ndarray
    q: np.ndarray
    est: np.ndarray
    u2: np.ndarray
    V: np.ndarray
    state_names: tuple[str, ...]

    def final(self, name: str) -> float:
        return float(self.q[-1, self.state_names.index(name)])

    def late(self, name: str, t_from: float) -> np.ndarray:
        return self.q[self.t >= t_from, self.state_names.index(name)]


def loop_function(chain: Chain, truth: Mapping[str, float]) -> ca.Function:
    """(x = (q, drift estimates), v1*, path, p) -> (x_dot, u2, V) of the kinematic loop.

    ``truth`` gives each drift parameter's true value by name (the plant's, never
    the controller's: it enters only the model's q_dot).
    """
    veh = chain.vehicle
    blocks = dict(input_blocks(chain))
    xs = {name: ca.SX.sym(name, len(entries)) for name, entries in blocks.items()}
    conv = SympyToCasADi(symbol_table(chain, xs))
    params = veh.drift_parameters
    alpha = conv(chain.steering_law)
    fields = sp.Matrix(veh.drift)
    for p in params:
        fields += sp.Float(truth[str(p.symbol)]) * sp.Matrix(p.field)
    qdot = conv.matrix(fields * v1r) + conv.matrix(sp.Matrix(veh.steer)) * alpha
    rates = []
    for p in params:
        full = chain.final_zeta[p] - delta1 * (p.estimate - p.center)
        rate, _ = sliding_projection_update(p.estimate, full, p.lower, p.upper, 0)
        rates.append(conv(rate))
    V = conv(chain.V() + sp.Add(*[(p.estimate - sp.Float(truth[str(p.symbol)])) ** 2
                                  / (2 * p.gain) for p in params]))
    # The steering law reads q, the drift estimates, v1*, the path and p only (not v,
    # the input-gain estimates or Ts): a Function of exactly these fails otherwise.
    x = ca.vertcat(xs["q"], xs["est"][:len(params)])
    return ca.Function("kinematic_loop", [x, xs["ref"][0], xs["path"], xs["p"]],
                       [ca.vertcat(qdot, *rates), alpha, V], ["x", "v1r", "path", "p"],
                       ["x_dot", "u2", "V"])


def circle_run(chain: Chain, p_values: Mapping[str, float], truth: Mapping[str, float],
               q0: Sequence[float], est0: Sequence[float], *, v1_ref: float, radius: float,
               t_end: float, n_out: int = 401, rtol: float = 1e-10, atol: float = 1e-12
               ) -> KinematicRun:
    """Integrate the kinematic loop on a circle of ``radius`` (counter-clockwise)."""
    veh = chain.vehicle
    names = [str(p) for p in controller_params(chain)]
    missing = [n for n in names if n not in p_values]
    if missing:
        raise ValueError(f"no value for the controller parameters {missing}")
    p = ca.DM([p_values[n] for n in names])
    path = ca.DM([1.0 / radius] + [0.0] * veh.curvature_order)
    f = loop_function(chain, truth)
    x = ca.SX.sym("x", f.size1_in(0))
    ode = {"x": x, "ode": f(x, v1_ref, path, p)[0]}
    grid = np.linspace(0.0, t_end, n_out)
    integ = ca.integrator("kin", "cvodes", ode, 0.0, grid,
                          {"reltol": rtol, "abstol": atol, "max_num_steps": 200000})
    x0 = ca.DM([*q0, *est0])
    X = np.array(integ(x0=x0)["xf"]).T
    X = np.vstack([np.array(x0).ravel(), X]) if X.shape[0] == n_out - 1 else X
    out = np.array([np.array(f(xk, v1_ref, path, p)[1:3], dtype=float).ravel() for xk in X])
    nq = len(veh.q)
    return KinematicRun(t=grid, q=X[:, :nq], est=X[:, nq:], u2=out[:, 0], V=out[:, 1],
                        state_names=veh.state_names)


def lyapunov_envelope(chain: Chain, p_values: Mapping[str, float],
                      truth: Mapping[str, float], v1_ref: float, V0: float, t: np.ndarray
                      ) -> np.ndarray:
    """The bound V(0) e^{-mu1 t} + mu2/mu1 (1 - e^{-mu1 t}) Step n guarantees."""
    veh = chain.vehicle
    k_min = min(p_values[str(k)] for k in chain.gains)
    mu1 = 2 * k_min * v1_ref
    mu2 = 0.0
    for p in veh.drift_parameters:
        d1, gam = p_values[str(delta1)], p_values[str(p.gain)]
        mu1 = min(mu1, d1)
        mu2 += d1 * (truth[str(p.symbol)] - p_values[str(p.center)]) ** 2 / (2 * gam)
        mu2 += RHO * p_values[str(delta2)]
    decay = np.exp(-mu1 * t)
    return V0 * decay + (mu2 / mu1) * (1 - decay) if mu2 else V0 * decay

