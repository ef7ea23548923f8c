"""The closed loop of a scenario as one CasADi expression: controller + plant + path + speed.

Everything comes from the generated functions (``generated/functions.casadi.json``):
the controller for the scenario's ``h`` (``nhtrack_controller`` / ``_lin``), whose
``est_dot`` output is the update laws (10), (14) in the sliding (Filippov) form of
the projection, and ``plant_path`` / ``plant_world``.  Here they are composed with
the parts of the scenario that have a closed form in CasADi: the curvature of the
path and its three derivatives at ``s`` (circle, line, sinusoidal; a table path's
interval polynomials, :func:`table_jet`), the speed
reference ``v1*(t)``, the disturbance ``d(t)`` and the friction ``f(v)``.

Path frame: the state is ``(s, d, theta, beta, v1, v2, bhat, chat)``, model (1)-(2).
World frame: ``(x, y, psi, beta, v1, v2, bhat, chat)`` with ``(s, d, theta)`` the
*exact* projection of the pose on the path in closed form (circle: polar angle and
radius; line: dot products), so the controller sees what a perfect localisation
system would give; ``s`` is only needed through ``curv(s)``, constant on both, so
the branch cut of the polar angle never enters the dynamics.  The sinusoidal path
has no closed-form projection (its position is a quadrature): its world frame runs
in the RK4 loop, and the path frame is the reference (docs/simulation.md, "World
frame").

The estimates reach the law clamped onto their intervals: the sliding form keeps
the exact solution inside, but an integrator's iterate may overshoot a bound by
the tolerance, and the clamped value is what the guarded C law would require.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from runtime.control import artifacts
from runtime.sim import paths
from runtime.sim.scenario import Frame, Scenario, SpeedKind

#: State names per frame (the order of the integrated vector).
PATH_STATE = ("s", "d", "theta", "beta", "v1", "v2", "bhat", "chat")
WORLD_STATE = ("x", "y", "psi", "beta", "v1", "v2", "bhat", "chat")


class Unsupported(ValueError):
    """The scenario's closed loop has no closed form here (the reason is the message)."""


def unsupported(sc: Scenario) -> str | None:
    """Why the engine cannot run ``sc`` (None if it can)."""
    path = sc.path.path
    if isinstance(path, paths.TabulatedPath):
        if sc.integration.frame is Frame.WORLD:
            return (f"a {type(path).__name__}'s projection (Newton on the table) has no "
                    "CasADi form: run it in the path frame, the reference")
    elif not isinstance(path, (paths.Circle, paths.StraightLine, paths.SinusoidalCurvature)):
        return (f"a {type(path).__name__} has no closed-form curvature in CasADi "
                "(circle, line, sinusoidal and table paths: CSV, SplinePath, TabulatedPath)")
    if sc.integration.frame is Frame.WORLD and isinstance(path, paths.SinusoidalCurvature):
        return ("the sinusoidal path has no closed-form projection (world frame): run it in "
                "the path frame, the reference (docs/simulation.md)")
    if sc.integration.frame is Frame.PATH and sc.robot.slope != 0.0:
        return "the path-frame model supports flat ground only"
    for name in ("noise", "saturation"):  # sections that act in the Python loop only
        if getattr(sc, name, None) is not None:
            return f"[{name}] acts on the law in the Python loop"
    return None


def curvature_jet(path: paths.Path, s: ca.SX) -> ca.SX:
    """``(curv, curv', curv'', curv''')`` at ``s`` in closed form."""
    if isinstance(path, paths.Circle):
        k = (1.0 if path.ccw else -1.0) / path.radius
        return ca.vertcat(k, 0, 0, 0)
    if isinstance(path, paths.StraightLine):
        return ca.SX.zeros(4)
    if isinstance(path, paths.SinusoidalCurvature):
        a, w = path.amplitude, 2 * math.pi / path.wavelength
        sn, cs = ca.sin(w * s), ca.cos(w * s)
        return ca.vertcat(a * sn, a * w * cs, -a * w**2 * sn, -a * w**3 * cs)
    if isinstance(path, paths.TabulatedPath):
        return table_jet(path, s)
    raise Unsupported(f"{type(path).__name__}: no closed-form curvature")


def table_jet(path: paths.TabulatedPath, s: ca.SX) -> ca.SX:
    """``(curv, curv', curv'', curv''')`` of a table path at ``s``: the interval
    polynomial ``curv(i h + u) = sum_m c_m u^m`` of the interval that holds ``s``
    (``TabulatedPath.curvature_table``, the same C^3 Hermite polynomials the Python loop
    and the compiled rollout evaluate), ``s`` modulo the length on a closed path.

    The row is looked up by a linear interpolant evaluated at the interval's index
    (exactly a grid point, so the row itself; O(log n) per evaluation, one call node in
    the SX graph); ``floor`` has a zero derivative, so the Jacobian is the polynomial's.
    Beyond the ends of an open path the end intervals' polynomials extrapolate (the run
    stops at the end: ``runtime.sim.engine._run``).
    """
    coef = path.curvature_table()
    n, h = len(coef), path.spacing
    if path.closed:
        s = s - path.length * ca.floor(s / path.length)
    i = ca.fmin(ca.fmax(ca.floor(s / h), 0), n - 1)
    u = s - i * h
    grid = np.arange(max(n, 2), dtype=float)
    rows = coef if n > 1 else np.vstack([coef, coef])
    c = ca.interpolant("curvature_table", "linear", [grid], rows.ravel())(i)
    jet = []
    for k in range(4):  # the k-th derivative of the polynomial, by Horner in u
        acc = ca.SX(0)
        for m in range(7, k - 1, -1):
            acc = acc * u + math.perm(m, k) * c[m]
        jet.append(acc)
    return ca.vertcat(*jet)


def project(path: paths.Path, x: ca.SX, y: ca.SX, psi: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Exact path coordinates ``(s, d, theta)`` of the pose (circle, line) in closed form.

    ``s`` of the circle is the polar angle times the radius, in (-pi R, pi R]: correct
    up to whole laps (unwrapped when recorded); the dynamics do not depend on it.
    """
    if isinstance(path, paths.Circle):
        sign = 1.0 if path.ccw else -1.0
        cx, cy = path.center
        rx, ry = x - cx, y - cy
        angle = ca.atan2(ry, rx)
        rho = ca.sqrt(rx * rx + ry * ry)
        s = sign * angle * path.radius
        d = sign * (path.radius - rho)
        heading = angle + sign * math.pi / 2
    elif isinstance(path, paths.StraightLine):
        c, sn = math.cos(path.angle), math.sin(path.angle)
        ox, oy = path.origin
        s = (x - ox) * c + (y - oy) * sn
        d = -(x - ox) * sn + (y - oy) * c
        heading = path.angle
    else:
        raise Unsupported(f"{type(path).__name__}: no closed-form projection")
    dpsi = psi - heading
    return s, d, ca.atan2(ca.sin(dpsi), ca.cos(dpsi))


def speed_reference(sc: Scenario, t: ca.SX) -> ca.SX:
    """``(v1*(t), dv1*/dt)`` of the scenario's profile (``SpeedProfile.__call__``)."""
    sp = sc.speed
    if sp.kind is SpeedKind.CONSTANT:
        return ca.vertcat(sp.v, 0)
    if sp.kind is SpeedKind.RAMP:
        u = (t - sp.t_start) / sp.duration
        dv = sp.v_end - sp.v
        inside = ca.logic_and(u > 0, u < 1)
        v = ca.if_else(u <= 0, sp.v, ca.if_else(u >= 1, sp.v_end,
                                                 sp.v + dv * (1 - ca.cos(math.pi * u)) / 2))
        a = ca.if_else(inside, dv * math.pi / (2 * sp.duration) * ca.sin(math.pi * u), 0)
        return ca.vertcat(v, a)
    w = 2 * math.pi / sp.period
    return ca.vertcat(sp.v + sp.amplitude * ca.sin(w * t), sp.amplitude * w * ca.cos(w * t))


def generalized_forces(sc: Scenario, t: ca.SX, v1: ca.SX, v2: ca.SX) -> ca.SX:
    """Disturbance + friction ``(f1, f2)`` (``loop.uncertainty`` without a user callable)."""
    f = ca.SX.zeros(2)
    if sc.disturbance is not None:
        b, a, fr, ph = (sc.disturbance.bias, sc.disturbance.amplitude,
                        sc.disturbance.frequency, sc.disturbance.phase)
        f += ca.vertcat(*[b[i] + a[i] * ca.sin(2 * math.pi * fr[i] * t + ph[i])
                          for i in range(2)])
    if sc.friction is not None:
        c, k, lim, e = (sc.friction.coulomb, sc.friction.viscous, sc.friction.limit,
                        sc.friction.v_eps)
        raw = [c[i] * ca.tanh(v / e) + k[i] * v for i, v in enumerate((v1, v2))]
        f += ca.vertcat(*[-ca.fmin(ca.fmax(raw[i], -lim[i]), lim[i]) for i in range(2)])
    return f


@dataclasses.dataclass(frozen=True)
class ClosedLoop:
    """The closed loop of one scenario as CasADi functions of ``(t, x)``.

    Attributes
    ----------
    frame : Frame
        Path or world frame (the meaning of ``x``, :data:`PATH_STATE` / :data:`WORLD_STATE`).
    rhs : casadi.Function
        ``(t, x) -> (xdot, tau)``: the closed-loop vector field and the torques.
    measure : casadi.Function
        ``(t, x) -> (q, v, est, ref, path, forces)``: the controller's inputs
        (``est`` clamped), for evaluating the guarded law on an output grid, and the
        non-parametric generalized forces.
    controller : str
        Name of the generated law in use.
    """

    frame: Frame
    rhs: ca.Function
    measure: ca.Function
    controller: str

    @property
    def state(self) -> tuple[str, ...]:
        return PATH_STATE if self.frame is Frame.PATH else WORLD_STATE


def closed_loop(sc: Scenario) -> ClosedLoop:
    """Compose the generated controller and plant with the scenario's path, speed and forces.

    Raises
    ------
    Unsupported
        See :func:`unsupported`.
    """
    why = unsupported(sc)
    if why is not None:
        raise Unsupported(why)
    path, frame = sc.path.path, sc.integration.frame
    name = artifacts.layout().controllers[sc.h.value]
    law = artifacts.casadi_function(name)
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 8)
    beta, v1, v2, bh, ch = x[3], x[4], x[5], x[6], x[7]
    if frame is Frame.PATH:
        s, d, theta = x[0], x[1], x[2]
    else:
        s, d, theta = project(path, x[0], x[1], x[2])
    (b_l, b_u), (c_l, c_u) = sc.controller.estimate_bounds
    q = ca.vertcat(s, d, theta, beta)
    v = ca.vertcat(v1, v2)
    est = ca.vertcat(ca.fmin(ca.fmax(bh, b_l), b_u), ca.fmin(ca.fmax(ch, c_l), c_u))
    ref = speed_reference(sc, t)
    jet = curvature_jet(path, s)
    tau, est_dot, _, _ = law(q, v, est, ref, jet, ca.DM(sc.controller.to_vector()), 0.0)
    forces = generalized_forces(sc, t, v1, v2)
    theta_plant = ca.DM(sc.robot.as_vector())
    if frame is Frame.PATH:
        qdot, vdot = artifacts.casadi_function("plant_path")(q, v, tau, forces, jet[0],
                                                             theta_plant)
        xdot = ca.vertcat(qdot, vdot, est_dot)
    else:
        pose_dot = artifacts.casadi_function("plant_world")(x[:6], tau, forces, theta_plant)
        xdot = ca.vertcat(pose_dot, est_dot)
    rhs = ca.Function("closed_loop", [t, x], [xdot, tau], ["t", "x"], ["xdot", "tau"])
    measure = ca.Function("measure", [t, x], [q, v, est, ref, jet, forces],
                          ["t", "x"], ["q", "v", "est", "ref", "path", "forces"])
    return ClosedLoop(frame=frame, rhs=rhs, measure=measure, controller=name)
