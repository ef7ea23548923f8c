"""One control period of the true robot, compiled: RK4 substeps with the torques held.

Plant side of the separation (used only by :mod:`.loop`, which owns the true robot;
no controller module imports this).  Between two samples the loop holds the
demanded torques (zero-order hold) and integrates the world-frame plant
(``plant_world`` of ``generated/``) by ``substeps`` classical RK4 steps.  Written in
Python that is 16 calls of the compiled plant and the RK4 arithmetic per sample,
~70 % of a comparison run; here the same arithmetic, in the same order, is one
CasADi SX function generated to C and compiled into the build cache
(:func:`runtime.control.build.ensure_library`, flags ``-ffp-contract=off``): one call
per sample.

The state carries a first-order **steering actuator** beside the robot: ``a2`` is
the steering torque the actuator applies, ``a2' = (tau2_cmd - a2) / T`` with
``lag = 1/T`` an input (``lag = 0``: no actuator dynamics, the demanded torque is
applied as is and ``a2`` just copies it).  The robot's parameters
(``theta_plant``) are an input too, so a load shift is a change of input between
two samples.

Inputs: ``x`` (x, y, psi, beta, v1, v2), ``tau`` (drive, steering torque demanded
and limited), ``a2`` (the actuator's torque at the start of the period),
``theta_plant``, ``h`` (the substep) and ``lag``; outputs ``x_next`` and ``a2_next``.
"""

from __future__ import annotations

import threading

import casadi as ca

from runtime.control import artifacts, build
from runtime.sim.plant import FunctionKernel

_NAME = "compare_plant_step"
_LIBS: dict[tuple[int, str], ca.Function] = {}
_LOCK = threading.Lock()


def step_function(substeps: int) -> ca.Function:
    """The SX function of one period with ``substeps`` RK4 steps (module docstring)."""
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"substeps={substeps!r}: must be an integer >= 1")
    plant = artifacts.casadi_function("plant_world")
    n_theta = plant.numel_in(3)
    x = ca.SX.sym("x", 6)
    tau = ca.SX.sym("tau", 2)
    a2 = ca.SX.sym("a2")
    theta = ca.SX.sym("theta_plant", n_theta)
    h = ca.SX.sym("h")
    lag = ca.SX.sym("lag")
    zero = ca.SX.zeros(2)
    has_lag = lag > 0

    def rhs(xs, a):
        applied = ca.vertcat(tau[0], ca.if_else(has_lag, a, tau[1]))
        return plant(xs, applied, zero, theta), lag * (tau[1] - a)

    h2, h6 = h / 2, h / 6
    xs, a = x, ca.if_else(has_lag, a2, tau[1])
    for _ in range(substeps):
        k1, l1 = rhs(xs, a)
        k2, l2 = rhs(xs + h2 * k1, a + h2 * l1)
        k3, l3 = rhs(xs + h2 * k2, a + h2 * l2)
        k4, l4 = rhs(xs + h * k3, a + h * l3)
        xs = xs + h6 * (k1 + 2 * (k2 + k3) + k4)
        a = a + h6 * (l1 + 2 * (l2 + l3) + l4)
    return ca.Function(_NAME, [x, tau, a2, theta, h, lag], [xs, a],
                       ["x", "tau", "a2", "theta_plant", "h", "lag"], ["x_next", "a2_next"])


def compiled_step(substeps: int) -> ca.Function:
    """:func:`step_function` compiled (built once per substep count and cached on disk)."""
    root = str(build.cache_root().resolve())
    with _LOCK:
        key = (substeps, root)
        if key not in _LIBS:
            fn = step_function(substeps)
            name = f"{_NAME}_{substeps}"
            gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            gen.add(fn)
            code = gen.dump().encode()
            lib = build.ensure_library(root, sources=build.Sources({f"{name}.c": code},
                                                                  (f"{name}.c",)))
            _LIBS[key] = ca.external(_NAME, str(lib.path))
        return _LIBS[key]


def step_kernel(substeps: int) -> FunctionKernel:
    """A :class:`~runtime.sim.plant.FunctionKernel` of the compiled period step."""
    return FunctionKernel(compiled_step(substeps))
