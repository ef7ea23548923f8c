"""diff_drive: a differential-drive robot (unicycle kinematics), wheel torques as inputs.

Path coordinates q = (s, d, theta) of the axle midpoint P, theta the heading
relative to the path tangent; v = (v1, v2) = (forward speed of P, yaw rate omega);
u1 = v1 cos(theta)/(1 - curv d) the progress speed and u2 = omega, so::

    g1 = [1, (1 - curv d) tan(theta), -curv],  g2 = [0, 0, 1]

and no unknown enters the kinematics. Chain length 2: z2 = h(d), z3; omega appears
in dz3/dt through L_g2 L_g1 z2 = h'(d) (1 - curv d) / cos^2(theta) > 0.

Mechanics: body mass m with its centre G a distance a ahead of P (so the
Christoffel terms of a configuration-dependent M_p appear: C = m a omega [[0, -1],
[1, 0]]), yaw inertia I about G, wheel spin inertia neglected (as the paper does
for the car, so the wheel radius enters only B). The wheels' torques
tau = (tau_right, tau_left) at radius r and track W give::

    B = [[1/r, 1/r], [W/(2r), -W/(2r)]] = diag(c, w) [[1, 1], [1, -1]]

with two unknown input gains c = 1/r in [1/r_max, 1/r_min] and
w = W/(2r) in [W_min/(2 r_max), W_max/(2 r_min)] (the pipeline's Step 4 takes one
unknown gain per channel, each with its own update law (14)).

Inertia lower bounds: M = diag(m, I + m a^2) is diagonal, so J_1 = m >= m_min and
J_2 = I + m a^2 >= I_min.
"""

from __future__ import annotations

from collections.abc import Mapping

import sympy as sp

from derive.pipeline.symbols import curv, d, v2
from derive.pipeline.vehicle import (
    Bounds,
    Coordinate,
    Dynamics,
    InputGain,
    KnownBound,
    SteadyState,
    Vehicle,
    d_coordinate,
    one_minus_curv_d_positive,
    s_coordinate,
)

GRAVITY = sp.Rational(981, 100)

theta = sp.Symbol("theta", real=True)
x, y, psi = sp.symbols("x y psi", real=True)
xd, yd, psid = sp.symbols("xd yd psid", real=True)
tau_right, tau_left = sp.symbols("tau_right tau_left", real=True)
m, I, a, r, W = sp.symbols("m I a r W", positive=True)
slope = sp.Symbol("slope", real=True)

c, w = sp.symbols("c w", positive=True)
chat, what = sp.symbols("chat what", real=True)
gamma2, gamma3 = sp.symbols("gamma2 gamma3", positive=True)
c0, w0 = sp.symbols("c0 w0", positive=True)
r_min, r_max, W_min, W_max = sp.symbols("r_min r_max W_min W_max", positive=True)
m_min, I_min = sp.symbols("m_min I_min", positive=True)
m_max, I_max, a_max, g_slope_max = sp.symbols("m_max I_max a_max g_slope_max",
                                              nonnegative=True)


def mass_centre() -> sp.Matrix:
    return sp.Matrix([x + a * sp.cos(psi), y + a * sp.sin(psi)])


def kinetic_energy() -> sp.Expr:
    """T = m |G_dot|^2 / 2 + I psi_dot^2 / 2 (I about the mass centre G)."""
    G_dot = mass_centre().jacobian(sp.Matrix([x, y, psi])) * sp.Matrix([xd, yd, psid])
    return m * (G_dot[0] ** 2 + G_dot[1] ** 2) / 2 + I * psid**2 / 2


def actuator_power() -> sp.Expr:
    """tau_right, tau_left times the wheels' spin rates (v_forward +- W psi_dot/2)/r."""
    forward = xd * sp.cos(psi) + yd * sp.sin(psi)
    return (tau_right * (forward + W * psid / 2) + tau_left * (forward - W * psid / 2)) / r


def bounds() -> Bounds:
    """||M|| = max(m, I + m a^2); ||C|| = m a |omega|; ||G|| = m g sin(slope) sqrt(1 + a^2)."""
    return Bounds(
        f_M=sp.Max(m_max, I_max + m_max * a_max**2), f_C=m_max * a_max * sp.Abs(v2),
        f_G=m_max * g_slope_max * sp.sqrt(1 + a_max**2),
        params=(m_max, I_max, a_max, g_slope_max), defaults=(20.0, 2.0, 0.2, 0.0),
        description="differential drive: mass m a distance a ahead of the axle, yaw inertia I",
        holds_on=((m, 0, m_max), (I, 0, I_max), (a, 0, a_max),
                  (slope, -sp.asin(g_slope_max / GRAVITY), sp.asin(g_slope_max / GRAVITY))))


def predict_steady(radius: float, geometry: Mapping[str, float]) -> dict[str, float]:
    """On a circle of radius R (of P), omega = v/R; the wheels roll at (v +- omega W/2)/r."""
    half = geometry["W"] / 2
    return {"wheel_speed_ratio": (radius + half) / (radius - half)}


def measure_steady(values: Mapping[str, float]) -> dict[str, float]:
    """Outer over inner wheel speed; the right wheel is the outer one on a left turn."""
    half = values["W"] / 2
    v, omega = values["v1"], values["v2"]
    return {"wheel_speed_ratio": float((v + omega * half) / (v - omega * half))}


def steady_state() -> SteadyState:
    return SteadyState(names=("wheel_speed_ratio",), predict=predict_steady,
                       measure=measure_steady,
                       formulas=(("wheel_speed_ratio", "(R + W/2) / (R - W/2)"),))


def diff_drive() -> Vehicle:
    """The differential-drive robot: unknown wheel radius and track in the input gains."""
    one_minus = 1 - curv * d
    dyn = Dynamics(
        world=(x, y, psi), world_rates=(xd, yd, psid),
        kinematic_map=sp.Matrix([[sp.cos(psi), 0], [sp.sin(psi), 0], [0, 1]]),
        kinetic_energy=kinetic_energy(),
        potential=m * GRAVITY * sp.sin(slope) * mass_centre()[0],
        actuator_power=actuator_power(), torques=(tau_right, tau_left),
        parameters=(m, I, a, r, W, slope), frame=(x, y, psi), bounds=bounds(),
        inertia_lower_bounds=(m_min, I_min), slope=slope,
        description="mass m at G = P + a (cos psi, sin psi), yaw inertia I about G")
    return Vehicle(
        name="diff_drive",
        description="differential-drive robot: unicycle kinematics, two driven wheels",
        coordinates=(s_coordinate(), d_coordinate(),
                     Coordinate(theta, "heading relative to the path tangent", sp.pi / 2,
                                "theta_within_half_pi")),
        drift=sp.Matrix([1, one_minus * sp.tan(theta), -curv]),
        steer=sp.Matrix([0, 0, 1]),
        drift_parameters=(),
        input_gains=(
            InputGain(symbol=c, channel=0, estimate=chat, gain=gamma2, center=c0,
                      lower=1 / r_max, upper=1 / r_min, plant_value=1 / r,
                      meaning="c = 1/r, the inverse wheel radius"),
            InputGain(symbol=w, channel=1, estimate=what, gain=gamma3, center=w0,
                      lower=W_min / (2 * r_max), upper=W_max / (2 * r_min),
                      plant_value=W / (2 * r), meaning="w = W/(2 r), half track over radius"),
        ),
        psi=(one_minus / sp.cos(theta), sp.Integer(1)), chain_length=2,
        known_bounds=(KnownBound(r_min, r_max, "wheel radius r", (0.03, 0.3)),
                      KnownBound(W_min, W_max, "track width W", (0.2, 1.0))),
        dynamics=dyn, extra_conditions=(one_minus_curv_d_positive(),),
        velocity_names=("v1", "omega"), torque_names=("tau_right", "tau_left"),
        steady_state=steady_state(),
    )
