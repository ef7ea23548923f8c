"""The steady state of the closed loop on a circle: where it is, and how it is approached.

On a circle (constant curvature kappa), at a constant speed reference v1* and with a
constant force on the true robot (friction at constant speed, a push), the closed loop
of the true plant and the generated law does not depend on s. A steady state is a
state y = (d, theta, beta, v1, v2, bhat, chat, what1, what2) where its right-hand side
vanishes. For the offset-free law (delta1 = 0, offset estimates what) the argument
of docs/offset-free-law.md says every steady state with the estimates inside their
boxes has z = 0 and u~ = 0, so d = theta = 0, v1 = v1*, tan(beta) = kappa l and
bhat = 1/l; chat is free and what holds the force. :func:`equilibrium` builds that
state (solving the two linear equations v_dot = 0 for what), checks that the
right-hand side vanishes there, and linearizes the closed loop: the eigenvalues of
its Jacobian say how the steady state is approached (one zero eigenvalue along the
family of steady states chat -> what1, the rest in the open left half-plane).

For the paper's law (delta1 > 0) the same state is not a steady state: the leakage
moves bhat away from 1/l (bhat_dot = -delta1 (1/l - b0)), which is where its offset
in d comes from.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from derive.controller import ControllerBuild
from derive.plant import plant_functions

#: The state of the circle's closed loop (s is left out: nothing depends on it).
STATE: tuple[str, ...] = ("d", "theta", "beta", "v1", "v2", "bhat", "chat", "what1", "what2")


@dataclass(frozen=True)
class SteadyState:
    """A state of the circle's closed loop, its right-hand side and its linearization."""

    state: dict[str, float]
    #: max |rhs| over the entries of y (0 at a steady state, up to rounding).
    rhs_max: float
    #: The entry of the right-hand side that is largest in magnitude, and its value.
    rhs_largest: tuple[str, float]
    #: Eigenvalues of the Jacobian d rhs / d y (sorted by real part, largest first).
    eigenvalues: tuple[complex, ...]
    tau: tuple[float, float]

    def as_dict(self) -> dict:
        ev = self.eigenvalues
        return {"state": self.state, "rhs_max": self.rhs_max,
                "rhs_largest": {"entry": self.rhs_largest[0], "value": self.rhs_largest[1]},
                "eigenvalues_real": [e.real for e in ev],
                "eigenvalues_imag": [e.imag for e in ev], "tau": list(self.tau)}


def circle_closed_loop(build: ControllerBuild) -> ca.Function:
    """(y, p, truth, force, kappa, v1r) -> (rhs, tau): the closed loop on a circle, Ts = 0."""
    plant = {f.name(): f for f in plant_functions()}["plant_path"]
    y = ca.SX.sym("y", len(STATE))
    p = ca.SX.sym("p", len(build.params))
    truth, force = ca.SX.sym("truth", 6), ca.SX.sym("force", 2)
    kappa, v1r = ca.SX.sym("kappa"), ca.SX.sym("v1r")
    q = ca.vertcat(0, y[0:3])
    out = build.controller(q=q, v=y[3:5], est=y[5:9], ref=ca.vertcat(v1r, 0),
                           path=ca.vertcat(kappa, 0, 0, 0), p=p, Ts=0)
    qdot, vdot = plant(q, y[3:5], out["tau"], force, kappa, truth)
    rhs = ca.vertcat(qdot[1:4], vdot, out["est_dot"])
    return ca.Function("circle_closed_loop", [y, p, truth, force, kappa, v1r],
                       [rhs, out["tau"]], ["y", "p", "truth", "force", "kappa", "v1r"],
                       ["rhs", "tau"])


def equilibrium(build: ControllerBuild, params: Mapping[str, float], truth: Sequence[float],
                force: Sequence[float], kappa: float, v1r: float, chat: float
                ) -> SteadyState:
    """The exact steady state on a circle: z = 0, u~ = 0, bhat = 1/l, what holding the force.

    ``params`` names every controller parameter; ``truth`` = (m, I, I_s, l, r, slope)
    with slope = 0; ``chat`` any value in its interval (the steady states form a
    family in chat). With u~ = 0 and z = 0 the law's torque is B1_hat^-1 what, so
    v_dot = 0 is linear in what and one Newton step solves it exactly.
    """
    f = circle_closed_loop(build)
    p = [float(params[n]) for n in build.params]
    l = float(truth[3])
    y = np.array([0.0, 0.0, math.atan(kappa * l), v1r, 0.0, 1 / l, chat, 0.0, 0.0])
    args = (p, list(truth), list(force), kappa, v1r)
    w = ca.SX.sym("w", 2)
    ysym = ca.vertcat(ca.DM(y[:7]), w)
    vdot = f(ysym, *args)[0][3:5]
    g = ca.Function("vdot_of_what", [w], [vdot, ca.jacobian(vdot, w)])
    r0, J = (np.array(x, float) for x in g([0.0, 0.0]))
    y[7:9] = np.linalg.solve(J, -r0.ravel())
    rhs, tau = (np.array(x, float).ravel() for x in f(y, *args))
    ysx = ca.SX.sym("y", len(STATE))
    jac = ca.Function("rhs_jacobian", [ysx], [ca.jacobian(f(ysx, *args)[0], ysx)])
    eig = np.linalg.eigvals(np.array(jac(y), float))
    k = int(np.argmax(np.abs(rhs)))
    return SteadyState(
        state=dict(zip(STATE, map(float, y), strict=True)), rhs_max=float(np.max(np.abs(rhs))),
        rhs_largest=(STATE[k], float(rhs[k])),
        eigenvalues=tuple(sorted((complex(e) for e in eig), key=lambda e: -e.real)),
        tau=(float(tau[0]), float(tau[1])))
