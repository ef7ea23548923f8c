"""car_trailer: the paper's car pulling one trailer hitched on its rear axle.

The trailer's axle midpoint T is the reference point on the path; the hitch is
the car's rear axle midpoint P, a known distance L_trailer ahead of T. Path
coordinates q = (s, d, theta_trailer, psi, phi): the trailer's heading relative
to the path tangent, the articulation angle psi = car heading - trailer heading,
the car's steering angle phi. v = (v1, v2) = (speed of P, phi_dot). The trailer
axle moves at v1 cos(psi) and turns at v1 sin(psi)/L_trailer, the car turns at
v1 tan(phi)/l; with u1 = ds/dt, i.e. v1 = u1 (1 - curv d)/(cos(theta_t) cos(psi))::

    g1 = [1, k tan(theta_t), k tan(psi)/(L cos(theta_t)) - curv,
          -k tan(psi)/(L cos(theta_t)), 0],                         k = 1 - curv d
    g3 = [0, 0, 0, k tan(phi)/(cos(theta_t) cos(psi)), 0],  g2 = [0, 0, 0, 0, 1]

with b = 1/l unknown (the car's wheelbase, in [1/l_max, 1/l_min]) and L_trailer
known (a run-time input). Chain length 4: z2 = h(d), z3 (theta_t), z4 (psi, through
theta_t_dot), z5 (phi, through b g3 in dz4/dt), and phi_dot appears in dz5/dt. b
enters steps 3 and 4 only, so the estimate enters z5 only, what the pipeline admits.
(An unknown trailer length would enter step 2 and make the estimate enter z4: the
pipeline refuses it, docs/vehicles.md.)

Mechanics: the car as in docs/plant.md (mass m at P, yaw inertia I about P,
steering inertia I_s, front-wheel drive with radius r, c = 1/r unknown), the
trailer's mass m_t at its axle T with yaw inertia I_t about T. World coordinates
p = (x, y, theta_w, psi, phi) with (x, y) = T and theta_w the trailer's heading.

Inertia lower bounds: M11 = m + m_t cos^2(psi) + I_t sin^2(psi)/L^2
+ (I + I_s) tan^2(phi)/l^2, M12 = I_s tan(phi)/l, M22 = I_s, so J_1 >= m >= m_min and
J_2 = I_s (M11 - I_s t^2/l^2)/M11 >= I_s I/(I + I_s) >= Is_min as for the car.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import sympy as sp

from derive.pipeline.symbols import curv, d, v1, v2
from derive.pipeline.vehicle import (
    Bounds,
    Coordinate,
    DriftParameter,
    Dynamics,
    InputGain,
    KnownBound,
    KnownConstant,
    SteadyState,
    Vehicle,
    d_coordinate,
    one_minus_curv_d_positive,
    s_coordinate,
)

GRAVITY = sp.Rational(981, 100)

theta_t, psi, phi = sp.symbols("theta_trailer psi phi", real=True)
x, y, theta_w = sp.symbols("x y theta_w", real=True)
xd, yd, thd, psid, phid = sp.symbols("xd yd theta_wd psid phid", real=True)
tau1, tau2 = sp.symbols("tau1 tau2", real=True)
m, I, I_s, l, r, m_t, I_t = sp.symbols("m I I_s l r m_t I_t", positive=True)
L = sp.Symbol("L_trailer", positive=True)
slope = sp.Symbol("slope", real=True)

b, c = sp.symbols("b c", positive=True)
bhat, chat = sp.symbols("bhat chat", real=True)
gamma1, gamma2 = sp.symbols("gamma1 gamma2", positive=True)
b0, c0 = sp.symbols("b0 c0", positive=True)
l_min, l_max, r_min, r_max = sp.symbols("l_min l_max r_min r_max", positive=True)
m_min, Is_min = sp.symbols("m_min Is_min", positive=True)
m_max, I_max, Is_max, mt_max, It_max, g_slope_max = sp.symbols(
    "m_max I_max Is_max mt_max It_max g_slope_max", nonnegative=True)

_P = (x, y, theta_w, psi, phi)
_P_DOT = (xd, yd, thd, psid, phid)


def hitch() -> sp.Matrix:
    """The car's rear axle midpoint P = T + L (cos theta_w, sin theta_w)."""
    return sp.Matrix([x + L * sp.cos(theta_w), y + L * sp.sin(theta_w)])


def front_point() -> sp.Matrix:
    """The car's front wheel contact F = P + l (cos, sin)(theta_w + psi)."""
    return hitch() + l * sp.Matrix([sp.cos(theta_w + psi), sp.sin(theta_w + psi)])


def _rate(point: sp.Matrix) -> sp.Matrix:
    return point.jacobian(sp.Matrix(_P)) * sp.Matrix(_P_DOT)


def kinematic_map() -> sp.Matrix:
    """p_dot = S v: no slip at the trailer axle, the car's rear axle and its front wheel."""
    return sp.Matrix([
        [sp.cos(psi) * sp.cos(theta_w), 0], [sp.cos(psi) * sp.sin(theta_w), 0],
        [sp.sin(psi) / L, 0], [sp.tan(phi) / l - sp.sin(psi) / L, 0], [0, 1],
    ])


def kinetic_energy() -> sp.Expr:
    """Car: m at P, I about P, I_s on the steering axis; trailer: m_t at T, I_t about T."""
    P_dot, car_rate = _rate(hitch()), thd + psid
    return (m * (P_dot[0] ** 2 + P_dot[1] ** 2) / 2 + I * car_rate**2 / 2
            + I_s * (car_rate + phid) ** 2 / 2 + m_t * (xd**2 + yd**2) / 2 + I_t * thd**2 / 2)


def actuator_power() -> sp.Expr:
    """Front drive: tau1/r along the front wheel at F; tau2 on the steering joint."""
    wheel = sp.Matrix([sp.cos(theta_w + psi + phi), sp.sin(theta_w + psi + phi)])
    return tau1 / r * (_rate(front_point()).T * wheel)[0] + tau2 * phid


def bounds() -> Bounds:
    """Known bounds of ||M||, ||C||, ||G|| (checked adversarially in the tests).

    The derived M (above) is positive definite: ||M||_2 <= trace(M), with
    m_t cos^2(psi) + I_t sin^2(psi)/L^2 <= max(m_t, I_t/L^2). The derived C is
    [[C11, 0], [I_s v2 sec^2(phi)/l, 0]] with
    C11 = (I + I_s) v2 tan(phi) sec^2(phi)/l^2
          + (I_t/L^2 - m_t) v1 sin(psi) cos(psi) (tan(phi)/l - sin(psi)/L),
    bounded through its Frobenius norm with |I_t/L^2 - m_t| <= max(I_t/L^2, m_t)
    and 1/l <= 1/l_min. On a slope ||G|| <= (m + m_t) g sin(slope).
    """
    t = sp.tan(phi)
    sec2 = 1 + t**2
    trailer = sp.Max(mt_max, It_max / L**2)
    f_M = m_max + trailer + (I_max + Is_max) * t**2 / l_min**2 + Is_max
    c11 = ((I_max + Is_max) * sp.Abs(t) * sec2 * sp.Abs(v2) / l_min**2
           + trailer * sp.Abs(v1 * sp.sin(psi) * sp.cos(psi))
           * (sp.Abs(t) / l_min + sp.Abs(sp.sin(psi)) / L))
    f_C = sp.sqrt(c11**2 + (Is_max * sec2 * sp.Abs(v2) / l_min) ** 2)
    return Bounds(f_M=f_M, f_C=f_C, f_G=(m_max + mt_max) * g_slope_max,
                  params=(m_max, I_max, Is_max, mt_max, It_max, g_slope_max),
                  defaults=(2.0, 2.0, 0.1, 2.0, 2.0, 0.0),
                  description="car with trailer: car as Figure 1, trailer mass at its axle",
                  holds_on=((m, 0, m_max), (I, 0, I_max), (I_s, 0, Is_max), (m_t, 0, mt_max),
                            (I_t, 0, It_max), (l, l_min, l_max),
                            (slope, -sp.asin(g_slope_max / GRAVITY),
                             sp.asin(g_slope_max / GRAVITY))))


def predict_steady(radius: float, geometry: Mapping[str, float]) -> dict[str, float]:
    """Trailer axle on a circle of radius R: it turns at v1 sin(psi)/L = v1 cos(psi)/R, so
    tan(psi) = L/R; the hitch runs on radius sqrt(R^2 + L^2), so tan(phi) = l/sqrt(R^2 + L^2)."""
    L_t, l_car = geometry["L_trailer"], geometry["l"]
    return {"articulation": math.atan(L_t / radius),
            "steer": math.atan(l_car / math.hypot(radius, L_t))}


def measure_steady(values: Mapping[str, float]) -> dict[str, float]:
    return {"articulation": float(values["psi"]), "steer": float(values["phi"])}


def steady_state() -> SteadyState:
    return SteadyState(names=("articulation", "steer"), predict=predict_steady,
                       measure=measure_steady,
                       formulas=(("articulation", "psi = atan(L_trailer / R)"),
                                 ("steer", "phi = atan(l / sqrt(R^2 + L_trailer^2))")))


def car_trailer() -> Vehicle:
    """The car with one trailer: unknown wheelbase l and wheel radius r, known L_trailer."""
    k, ct = 1 - curv * d, sp.cos(theta_t)
    dyn = Dynamics(
        world=_P, world_rates=_P_DOT, kinematic_map=kinematic_map(),
        kinetic_energy=kinetic_energy(),
        potential=GRAVITY * sp.sin(slope) * (m * hitch()[0] + m_t * x),
        actuator_power=actuator_power(), torques=(tau1, tau2),
        parameters=(m, I, I_s, l, r, m_t, I_t, L, slope), frame=(x, y, theta_w),
        bounds=bounds(), inertia_lower_bounds=(m_min, Is_min), slope=slope,
        description="car (m at P, I, I_s) and trailer (m_t at T, I_t about T)")
    return Vehicle(
        name="car_trailer",
        description="the paper's car pulling a trailer hitched on its rear axle",
        coordinates=(
            s_coordinate(), d_coordinate(),
            Coordinate(theta_t, "trailer heading relative to the path tangent", sp.pi / 2,
                       "theta_trailer_within_half_pi"),
            Coordinate(psi, "articulation angle: car heading - trailer heading", sp.pi / 2,
                       "psi_within_half_pi"),
            Coordinate(phi, "steering angle of the car's front wheel", sp.pi / 2,
                       "phi_within_half_pi")),
        drift=sp.Matrix([1, k * sp.tan(theta_t), k * sp.tan(psi) / (L * ct) - curv,
                         -k * sp.tan(psi) / (L * ct), 0]),
        steer=sp.Matrix([0, 0, 0, 0, 1]),
        drift_parameters=(DriftParameter(
            symbol=b, field=sp.Matrix([0, 0, 0, k * sp.tan(phi) / (ct * sp.cos(psi)), 0]),
            estimate=bhat, gain=gamma1, center=b0, lower=1 / l_max, upper=1 / l_min,
            plant_value=1 / l, meaning="b = 1/l, the car's inverse wheelbase"),),
        input_gains=(InputGain(
            symbol=c, channel=0, estimate=chat, gain=gamma2, center=c0, lower=1 / r_max,
            upper=1 / r_min, plant_value=1 / r, meaning="c = 1/r, the inverse wheel radius"),),
        psi=(k / (ct * sp.cos(psi)), sp.Integer(1)), chain_length=4,
        known_bounds=(KnownBound(l_min, l_max, "car wheelbase l", (0.5, 2.0)),
                      KnownBound(r_min, r_max, "drive wheel radius r", (0.1, 0.8))),
        known_constants=(KnownConstant(L, "trailer length, hitch to trailer axle", (0.5, 3.0)),),
        dynamics=dyn, extra_conditions=(one_minus_curv_d_positive(),),
        steady_state=steady_state(),
    )
