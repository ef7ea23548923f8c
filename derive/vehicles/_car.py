"""What the front- and rear-drive cars share: kinematics (3), inertia, bounds, domain.

The car of the paper's Figure 1: rear axle midpoint P, wheelbase l (unknown,
b = 1/l in [1/l_max, 1/l_min]), front wheel steered by beta, wheel radius r
(unknown, c = 1/r in [1/r_max, 1/r_min]). Path coordinates q = (s, d, theta, beta)
of P; v = (v1, v2) = (speed of P, beta_dot); u1 = v1 cos(theta)/(1 - curv d), u2 = v2.

Kinematics (the paper's g1, g2, g3)::

    g1 = [1, (1 - curv d) tan(theta), -curv, 0],  g2 = [0, 0, 0, 1],
    g3 = [0, 0, (1 - curv d) tan(beta) / cos(theta), 0]

Mechanics (docs/plant.md): body mass m at P, yaw inertia I about P, steering
inertia I_s about the steering axis (absolute rate psi_dot + beta_dot), ground
inclined by ``slope`` along world x. Only the actuator power differs between the
two cars (``front_drive_car``, ``rear_drive_car``).

Inertia lower bounds of the sampled-data layer: in v-coordinates the Schur
complements are J_1 = m + I tan^2(beta)/l^2 >= m_min and
J_2 = I_s (m + I t^2/l^2)/(m + (I + I_s) t^2/l^2) >= I_s I/(I + I_s) >= Is_min
(``derive.step4.inertia_lower_bounds``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import sympy as sp

from derive.pipeline.symbols import curv, d, v2
from derive.pipeline.vehicle import (
    Bounds,
    Coordinate,
    DriftParameter,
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

theta, beta = sp.symbols("theta beta", real=True)
# World configuration and its rates (docs/plant.md): P = (x, y), heading psi.
x, y, psi = sp.symbols("x y psi", real=True)
xd, yd, psid, betad = sp.symbols("xd yd psid betad", real=True)
tau1, tau2 = sp.symbols("tau1 tau2", real=True)
m, I, I_s, l, r = sp.symbols("m I I_s l r", positive=True)
slope = sp.Symbol("slope", real=True)

b, c = sp.symbols("b c", positive=True)
bhat, chat = sp.symbols("bhat chat", real=True)
gamma1, gamma2 = sp.symbols("gamma1 gamma2", positive=True)
b0, c0 = sp.symbols("b0 c0", positive=True)
l_min, l_max, r_min, r_max = sp.symbols("l_min l_max r_min r_max", positive=True)
m_min, Is_min = sp.symbols("m_min Is_min", positive=True)
m_max, I_max, Is_max, g_slope_max = sp.symbols("m_max I_max Is_max g_slope_max",
                                               nonnegative=True)

def kinematic_map() -> sp.Matrix:
    """p_dot = S(p) v: rolling without slip of both axles."""
    return sp.Matrix([[sp.cos(psi), 0], [sp.sin(psi), 0], [sp.tan(beta) / l, 0], [0, 1]])


def kinetic_energy() -> sp.Expr:
    """T: mass m at P, yaw inertia I about P, steering inertia I_s (rate psi_dot + beta_dot)."""
    return m * (xd**2 + yd**2) / 2 + I * psid**2 / 2 + I_s * (psid + betad) ** 2 / 2


def car_bounds() -> Bounds:
    """Known bounds of ||M||, ||C||, ||G|| (``derive.config.car_bounds``).

    M = [[m + (I + I_s) t^2/l^2, I_s t/l], [I_s t/l, I_s]], t = tan(beta), is
    positive definite, so ||M||_2 <= trace(M); C = sec^2(beta) beta_dot / l *
    [[(I + I_s) t/l, 0], [I_s, 0]] through its Frobenius norm; ||G|| <= m g sin(slope).
    """
    t = sp.tan(beta)
    f_M = m_max + (I_max + Is_max) * t**2 / l_min**2 + Is_max
    f_C = (1 + t**2) * sp.Abs(v2) / l_min * sp.sqrt(((I_max + Is_max) * t / l_min) ** 2
                                                    + Is_max**2)
    return Bounds(f_M=f_M, f_C=f_C, f_G=m_max * g_slope_max,
                  params=(m_max, I_max, Is_max, g_slope_max), defaults=(2.0, 2.0, 0.1, 0.0),
                  description="car: point mass at P, yaw inertia about P, steering inertia",
                  holds_on=((m, 0, m_max), (I, 0, I_max), (I_s, 0, Is_max), (l, l_min, l_max),
                            (slope, -sp.asin(g_slope_max / GRAVITY),
                             sp.asin(g_slope_max / GRAVITY))))


def predict_steady(radius: float, geometry: Mapping[str, float]) -> dict[str, float]:
    """On a circle of radius R (of P) the heading rate v1 tan(beta)/l equals v1/R."""
    return {"steer": math.atan(geometry["l"] / radius)}


def measure_steady(values: Mapping[str, float]) -> dict[str, float]:
    return {"steer": float(values["beta"])}


def steady_state() -> SteadyState:
    return SteadyState(names=("steer",), predict=predict_steady, measure=measure_steady,
                       formulas=(("steer", "beta = atan(l / R)"),))


def car(name: str, description: str, actuator_power: sp.Expr) -> Vehicle:
    """A car of Figure 1 with the given actuator power (in the world rates)."""
    one_minus = 1 - curv * d
    drift_b = DriftParameter(
        symbol=b, field=sp.Matrix([0, 0, one_minus * sp.tan(beta) / sp.cos(theta), 0]),
        estimate=bhat, gain=gamma1, center=b0, lower=1 / l_max, upper=1 / l_min,
        plant_value=1 / l, meaning="b = 1/l, the inverse wheelbase")
    gain_c = InputGain(
        symbol=c, channel=0, estimate=chat, gain=gamma2, center=c0, lower=1 / r_max,
        upper=1 / r_min, plant_value=1 / r, meaning="c = 1/r, the inverse drive wheel radius")
    dyn = Dynamics(
        world=(x, y, psi, beta), world_rates=(xd, yd, psid, betad),
        kinematic_map=kinematic_map(), kinetic_energy=kinetic_energy(),
        potential=m * GRAVITY * sp.sin(slope) * x, actuator_power=actuator_power,
        torques=(tau1, tau2), parameters=(m, I, I_s, l, r, slope), frame=(x, y, psi),
        bounds=car_bounds(), inertia_lower_bounds=(m_min, Is_min), slope=slope,
        description="mass m at P, yaw inertia I about P, steering inertia I_s")
    return Vehicle(
        name=name, description=description,
        coordinates=(s_coordinate(), d_coordinate(),
                     Coordinate(theta, "heading of PF relative to the path tangent",
                                sp.pi / 2, "theta_within_half_pi"),
                     Coordinate(beta, "steering angle of the front wheel", sp.pi / 2,
                                "beta_within_half_pi")),
        drift=sp.Matrix([1, one_minus * sp.tan(theta), -curv, 0]),
        steer=sp.Matrix([0, 0, 0, 1]),
        drift_parameters=(drift_b,), input_gains=(gain_c,),
        psi=(one_minus / sp.cos(theta), sp.Integer(1)), chain_length=3,
        known_bounds=(KnownBound(l_min, l_max, "wheelbase l", (0.5, 2.0)),
                      KnownBound(r_min, r_max, "drive wheel radius r", (0.1, 0.8))),
        dynamics=dyn, extra_conditions=(one_minus_curv_d_positive(),),
        torque_names=("tau1", "tau2"), steady_state=steady_state(),
    )


def front_point() -> sp.Matrix:
    """The front wheel's contact point F = P + l (cos psi, sin psi)."""
    return sp.Matrix([x + l * sp.cos(psi), y + l * sp.sin(psi)])


def world_velocity(point: sp.Matrix) -> sp.Matrix:
    """d(point)/dt in the world rates."""
    return point.jacobian(sp.Matrix([x, y, psi, beta])) * sp.Matrix([xd, yd, psid, betad])


def steering_power() -> sp.Expr:
    """tau2 acts on the wheel (+) and on the body (-): power tau2 * beta_dot."""
    return tau2 * ((psid + betad) - psid)

