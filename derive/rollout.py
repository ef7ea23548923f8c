"""A closed loop compiled whole: RK4 steps of the true robot under the controller.

The step works in the path frame (model (1) of the true robot, ``plant_path``),
which needs the curvature as a function of s in closed form. One family covers
the circle, the straight line and the varying-curvature path of the simulations:

    curv(s) = k0 + a sin(2 pi s / lambda)

Any other path (a user's centre line) runs as a table: ``rollout_step_poly`` and
``rollout_step_poly_zoh`` take one interval's degree-7 polynomial of the curvature,
``curv(s) = sum_m c_m (s - s_ref)^m`` (C^3 across the intervals), and the driver
hands each step the interval that holds its starting s (a step that crosses into
the next interval extrapolates its polynomial over < dt v1 ~ 0.1 mm).

The schemes are those of ``runtime.simulate`` in the path frame, operation for
operation (the compiled rollout must reproduce its trajectories to rounding):

* continuous: state X = (s, d, theta, beta, v1, v2, bhat, chat, what1, what2), the
  controller evaluated at every RK4 stage with Ts = 0 on the stage's estimates clamped
  onto [1/l_max, 1/l_min] x [1/r_max, 1/r_min] x [-w_max1, w_max1] x [-w_max2, w_max2]
  (the RK4 state itself is not clamped
  within the step), the estimates integrated with est_dot and clamped after it;
* sampled data: the controller once per step with Ts = dt, the torques held over
  the step, the estimates advanced by est_next (the controller runs once per
  step, as on a robot with a 1/dt control rate).

Both combine the stages as ``x + (dt/6) (k1 + 2 (k2 + k3) + k4)`` with the stage
points ``x + (dt/2) k``, as the Python loop does.  A hand-written C loop
(``runtime/csrc/nhtrack_rollout_driver.c``) calls the step function: it writes
each step straight into the trajectory and stops at the first domain exit,
which a fixed-length ``mapaccum`` could not (and measured ~10% slower per step).
"""

from __future__ import annotations

import casadi as ca

from derive.controller import ControllerBuild

STATE = ("s", "d", "theta", "beta", "v1", "v2", "bhat", "chat", "what1", "what2")
#: The slice of STATE that holds the estimates (the controller's ``est``).
EST = slice(6, 10)
PATH_COEFS = ("k0", "a", "lam")
#: The tabulated form: curv(s) = sum_m c_m (s - s_ref)^m, the degree-7 Hermite polynomial
#: of one interval of a path's table (runtime.sim.paths.TabulatedPath); the hand-written
#: driver passes the interval that holds the step's starting s.
POLY_COEFS = ("s_ref", "c0", "c1", "c2", "c3", "c4", "c5", "c6", "c7")


def curvature_family(s: ca.MX, coef: ca.MX) -> ca.MX:
    """(curv, curv', curv'', curv''') at s for curv = k0 + a sin(2 pi s / lambda)."""
    k0, a, lam = coef[0], coef[1], coef[2]
    w = 2 * ca.pi / lam
    sn, cs = ca.sin(w * s), ca.cos(w * s)
    return ca.vertcat(k0 + a * sn, a * w * cs, -a * w**2 * sn, -a * w**3 * cs)


def curvature_poly(s: ca.MX, coef: ca.MX) -> ca.MX:
    """(curv, curv', curv'', curv''') at s for curv = sum_m c_m (s - s_ref)^m, m = 0..7."""
    u = s - coef[0]
    c = [coef[1 + m] for m in range(8)]
    out = []
    for _ in range(4):
        val = c[-1]
        for cm in reversed(c[:-1]):
            val = val * u + cm
        out.append(val)
        c = [m * c[m] for m in range(1, len(c))]
    return ca.vertcat(*out)


def rollout_functions(build: ControllerBuild, plant_path: ca.Function
                      ) -> tuple[ca.Function, ...]:
    """One RK4 step of the closed loop: continuous and sampled-data, for the closed-form
    curvature family and for the interval polynomial of a tabulated path."""
    return (*_rollout_pair(build, plant_path, curvature_family, PATH_COEFS, ""),
            *_rollout_pair(build, plant_path, curvature_poly, POLY_COEFS, "_poly"))


def _rollout_pair(build: ControllerBuild, plant_path: ca.Function, curvature, coefs,
                  suffix: str) -> tuple[ca.Function, ca.Function]:
    ctrl = build.controller
    X = ca.MX.sym("x", len(STATE))
    p = ca.MX.sym("p", ctrl.size1_in("p"))
    theta_plant = ca.MX.sym("theta_plant", plant_path.size1_in("theta_plant"))
    coef = ca.MX.sym("path_coef", len(coefs))
    ref = ca.MX.sym("ref", 2)
    dt = ca.MX.sym("dt")
    zero2 = ca.MX.zeros(2)
    n_est = EST.stop - EST.start
    h2, h6 = dt / 2, dt / 6
    pn = {name: p[i] for i, name in enumerate(build.params)}
    lo = ca.vertcat(1 / pn["l_max"], 1 / pn["r_max"], -pn["w_max1"], -pn["w_max2"])
    hi = ca.vertcat(1 / pn["l_min"], 1 / pn["r_min"], pn["w_max1"], pn["w_max2"])

    def control(x, Ts, est):
        path = curvature(x[0], coef)
        return ctrl(q=x[0:4], v=x[4:6], est=est, ref=ref, path=path, p=p, Ts=Ts), path

    def clamp(est):
        return ca.fmin(ca.fmax(est, lo), hi)

    def rk4(k1, k2, k3, k4):
        return k1 + 2 * (k2 + k3) + k4

    def rhs(x, tau, est_dot, path):
        qdot, vdot = plant_path(x[0:4], x[4:6], tau, zero2, path[0], theta_plant)
        return ca.vertcat(qdot, vdot, est_dot)

    # Continuous: the controller at each RK4 stage, on clamped stage estimates.
    def f(x):
        out, path = control(x, 0, clamp(x[EST]))
        return rhs(x, out["tau"], out["est_dot"], path)

    out0, path0 = control(X, 0, clamp(X[EST]))
    k1 = rhs(X, out0["tau"], out0["est_dot"], path0)
    k2 = f(X + h2 * k1)
    k3 = f(X + h2 * k2)
    k4 = f(X + dt * k3)
    xn = X + h6 * rk4(k1, k2, k3, k4)
    xn = ca.vertcat(xn[0:6], clamp(xn[EST]))
    margins = build.domain(q=X[0:4], est=X[EST], ref=ref, path=path0, p=p)["margins"]
    ins = [X, p, theta_plant, coef, ref, dt]
    names_in = ["x", "p", "theta_plant", "path_coef", "ref", "dt"]
    names_out = ["x_next", "tau", "margins", "diag"]
    step = ca.Function("rollout_step" + suffix, ins, [xn, out0["tau"], margins, out0["diag"]],
                       names_in, names_out)

    # Sampled-data: torques held over the step, estimates advanced by est_next.
    outs, path_s = control(X, dt, X[EST])
    tau_h = outs["tau"]

    def g(x):
        path = curvature(x[0], coef)
        return rhs(x, tau_h, ca.MX.zeros(n_est), path)[0:6]

    y = X[0:6]
    j1 = rhs(X, tau_h, ca.MX.zeros(n_est), path_s)[0:6]
    j2 = g(ca.vertcat(y + h2 * j1, X[EST]))
    j3 = g(ca.vertcat(y + h2 * j2, X[EST]))
    j4 = g(ca.vertcat(y + dt * j3, X[EST]))
    yn = y + h6 * rk4(j1, j2, j3, j4)
    margins_s = build.domain(q=X[0:4], est=X[EST], ref=ref, path=path_s, p=p)["margins"]
    step_zoh = ca.Function("rollout_step" + suffix + "_zoh", ins,
                           [ca.vertcat(yn, outs["est_next"]), tau_h, margins_s, outs["diag"]],
                           names_in, names_out)

    return step, step_zoh
