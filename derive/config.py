"""Derivation configuration: the choice of h(d) and the known bound functions.

Everything numeric (gains, bounds, R, bound parameters) stays a symbol: it becomes
a run-time input of the generated functions, so changing a gain never needs a
re-derivation. What is fixed at derivation time is only structure: the form of
h(d) and the expressions of the bound functions f_M, f_C, f_G (assumption 2).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import sympy as sp

from derive.model import beta, d, q

# Run-time controller parameters, in the order of the generated ``p`` input.
k2, k3, k4 = sp.symbols("k2 k3 k4", positive=True)
kp11, kp12, kp22 = sp.symbols("kp11 kp12 kp22", real=True)
gamma1, gamma2 = sp.symbols("gamma1 gamma2", positive=True)
#: delta1 is the leakage of (10) and (14). The paper asks delta1 > 0; the offset-free
#: law runs at delta1 = 0 (adaptation by projection alone, docs/offset-free-law.md).
#: The symbol keeps its positive assumption (the expressions are continuous in
#: delta1 and none divides by it, tests/test_offset_free.py), so the generated
#: law of the other variants is the one derived before.
delta1, delta2 = sp.symbols("delta1 delta2", positive=True)
b0, c0 = sp.symbols("b0 c0", positive=True)
l_min, l_max, r_min, r_max = sp.symbols("l_min l_max r_min r_max", positive=True)
R = sp.symbols("R", positive=True)
eps_v = sp.symbols("eps_v", positive=True)
#: 1 selects the paper's printed Lambda_1 = k2 z2^2 + k3 z3^2 + k4 z4^2, 0 the derived one.
lambda_paper = sp.symbols("lambda_paper", real=True)

# Beyond the paper (Step 4 variants, all inert at their "paper" values: kappa_ts = 0
# or Ts = 0, k_b = 0, tau_max = +inf, gamma_w = w_max = 0). See derive/step4.py,
# docs/sampled-data.md and docs/offset-free-law.md.
#: Sampled-data boundary layer: delta2_eff,i = max(delta2, kappa_ts chi^2 Ts / J_lo,i).
kappa_ts = sp.symbols("kappa_ts", nonnegative=True)
#: Known lower bounds of the inertia: body mass (drive channel) and steering inertia.
m_min, Is_min = sp.symbols("m_min Is_min", positive=True)
#: Nonlinear damping that dominates R_b = (b - bhat) u~1 L_g3 V4 (Young's inequality).
k_b = sp.symbols("k_b", nonnegative=True)
#: Per-channel torque limits |tau_i| <= tau_max_i (every input is finite: the runtime
#: and the C API pass 1e30 for "no limit").
tau_max1, tau_max2 = sp.symbols("tau_max1 tau_max2", positive=True)
#: Plausibility threshold: a demanded |tau_i| above it raises the ``implausible`` flag.
tau_plausible = sp.symbols("tau_plausible", positive=True)
#: Offset compensation (the offset-free law): the estimates what1, what2 of a constant
#: part w0 of the unknown dynamics per velocity channel (u-coordinates), adapted with
#: the gains gamma_w1, gamma_w2 and projected onto |what_i| <= w_max_i, the known
#: bound of w0. gamma_w = 0 and w_max = 0: no compensation (the other laws).
gamma_w1, gamma_w2 = sp.symbols("gamma_w1 gamma_w2", nonnegative=True)
w_max1, w_max2 = sp.symbols("w_max1 w_max2", nonnegative=True)
#: Sample period of a sampled-data controller (0: continuous time), a run-time input.
Ts = sp.Symbol("Ts", nonnegative=True)

#: The Step 4 extensions beyond the paper, in the order of the generated ``p``.
EXTENSION_PARAMS: tuple[sp.Symbol, ...] = (
    kappa_ts, m_min, Is_min, k_b, tau_max1, tau_max2, tau_plausible,
    gamma_w1, gamma_w2, w_max1, w_max2,
)

#: Named points of the one generated law (run-time parameter values by name; the
#: runtime's ``LawVariant`` reads them from the manifest). Each variant sets every
#: extension it is defined by; delta1 only the offset-free law does (0: adaptation by
#: projection alone), the others keep the caller's.
LAW_VARIANTS: dict[str, dict[str, float]] = {
    "paper": {"kappa_ts": 0.0, "k_b": 0.0, "gamma_w1": 0.0, "gamma_w2": 0.0,
              "w_max1": 0.0, "w_max2": 0.0},
    "sampled": {"kappa_ts": 2.0, "k_b": 0.0, "gamma_w1": 0.0, "gamma_w2": 0.0,
                "w_max1": 0.0, "w_max2": 0.0},
    "corrected": {"kappa_ts": 2.0, "k_b": 1.0, "gamma_w1": 0.0, "gamma_w2": 0.0,
                  "w_max1": 0.0, "w_max2": 0.0},
    # gamma_w: the integrator's time constant is about g/gamma_w with g the channel's
    # gain on u~ (~5e3 at Section V's steady state in continuous time, where
    # chi^2/delta2 dominates); w_max: 2 N (drive, u-coordinates) and 0.5 N m
    # (steering) of constant force, which must hold the equilibrium what_1 =
    # (chat/c) w0_1 (docs/offset-free-law.md).
    "offset_free": {"kappa_ts": 2.0, "k_b": 1.0, "delta1": 0.0, "gamma_w1": 5000.0,
                    "gamma_w2": 5000.0, "w_max1": 2.0, "w_max2": 0.5},
}

CONTROLLER_PARAMS: tuple[sp.Symbol, ...] = (
    k2, k3, k4, kp11, kp12, kp22, gamma1, gamma2, delta1, delta2, b0, c0,
    l_min, l_max, r_min, r_max, R, eps_v, lambda_paper, *EXTENSION_PARAMS,
)

# Measured velocities (quasi-velocities of (2)); q_dot = S(q) v.
v1, v2 = sp.symbols("v1 v2", real=True)


class HFunction(enum.Enum):
    """Choice of z2 = h(d), Step 1 and Discussion (Section IV.B)."""

    TAN = "tan"  #: h(d) = (2R/pi) tan(pi d / (2R)), maps (-R, R) onto the reals
    IDENTITY = "identity"  #: h(d) = d, for straight paths (curv = 0)

    def expr(self) -> sp.Expr:
        if self is HFunction.TAN:
            return 2 * R / sp.pi * sp.tan(sp.pi * d / (2 * R))
        return d


@dataclass(frozen=True)
class BoundFunctions:
    """Known bounds of assumption 2: ||M(q)|| <= f_M, ||C(q, qdot)|| <= f_C, ||G(q)|| <= f_G.

    The expressions may use q = (s, d, theta, beta), the measured velocities
    v = (v1, v2) (qdot enters through them, qdot = S(q) v), the controller's known
    parameter bounds (l_min, l_max, r_min, r_max) and the named bound parameters
    ``params``, which become run-time inputs.
    """

    f_M: sp.Expr
    f_C: sp.Expr
    f_G: sp.Expr
    params: tuple[sp.Symbol, ...]
    defaults: tuple[float, ...]
    description: str = ""

    def __post_init__(self) -> None:
        if len(self.params) != len(self.defaults):
            raise ValueError(
                f"BoundFunctions.defaults has {len(self.defaults)} values for "
                f"{len(self.params)} params; one default per parameter is required"
            )
        allowed = set(q) | {v1, v2, l_min, l_max, r_min, r_max} | set(self.params)
        for name in ("f_M", "f_C", "f_G"):
            expr = sp.sympify(getattr(self, name))
            extra = expr.free_symbols - allowed
            if extra:
                raise ValueError(
                    f"bound function {name} uses {sorted(map(str, extra))}, which are not "
                    f"inputs; allowed: q (s, d, theta, beta), v (v1, v2), l_min, l_max, "
                    f"r_min, r_max and the bound params {[str(p) for p in self.params]}"
                )


def car_bounds() -> BoundFunctions:
    """Default bounds for the car of Figure 1 (see docs/plant.md for the model).

    With body mass m at P, yaw inertia I about P and steering inertia I_s,
    the reduced inertia matrix in v = (v1, v2) is
    ``M = [[m + (I + I_s) tan^2(beta)/l^2, I_s tan(beta)/l], [I_s tan(beta)/l, I_s]]``.
    It is positive definite, so ||M||_2 <= trace(M); each term is bounded with
    m <= m_max, I <= I_max, I_s <= Is_max, l >= l_min. The Coriolis matrix is
    ``C = sec^2(beta) beta_dot / l * [[(I + I_s) tan(beta)/l, 0], [I_s, 0]]``,
    bounded through its Frobenius norm. On a slope of angle <= slope_max,
    ||G|| <= m g sin(slope_max) =: m_max * g_slope_max.
    """
    m_max, I_max, Is_max, g_slope_max = sp.symbols("m_max I_max Is_max g_slope_max",
                                                   nonnegative=True)
    t = sp.tan(beta)
    f_M = m_max + (I_max + Is_max) * t**2 / l_min**2 + Is_max
    f_C = (1 + t**2) * sp.Abs(v2) / l_min * sp.sqrt(((I_max + Is_max) * t / l_min) ** 2
                                                    + Is_max**2)
    f_G = m_max * g_slope_max
    return BoundFunctions(
        f_M=f_M, f_C=f_C, f_G=f_G,
        params=(m_max, I_max, Is_max, g_slope_max),
        # Section V's robot has m = 1, I = 1; the defaults leave a factor 2 margin,
        # matching the robustness campaign's ranges m, I in [0.5, 2].
        defaults=(2.0, 2.0, 0.1, 0.0),
        description="car of Figure 1: point mass at P, yaw inertia about P, steering inertia",
    )


@dataclass(frozen=True)
class DeriveConfig:
    """What the derivation is asked to produce."""

    h: HFunction = HFunction.TAN
    bounds: BoundFunctions = field(default_factory=car_bounds)
    name: str = "nhtrack_controller"
    #: R recorded in the manifest as the default (the paper's circle: R = 5 m).
    R_default: float = 5.0

    def __post_init__(self) -> None:
        if not isinstance(self.h, HFunction):
            raise ValueError(
                f"h={self.h!r} is not a known h(d); allowed: {[m.value for m in HFunction]}"
            )
        if not self.name.isidentifier():
            raise ValueError(f"name={self.name!r} must be a C identifier")
        if not (self.R_default > 0):
            raise ValueError(f"R_default={self.R_default!r} is not allowed; R must be > 0 "
                             "(the half-width of the tube |d| < R around the path)")
