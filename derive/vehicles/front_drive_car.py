"""front_drive_car: the paper's robot (Figure 1), front wheel driven and steered.

Kinematics, inertia, bounds and domain are the car's (``derive.vehicles._car``).
The drive: the wheel torque tau1 pushes the ground contact with tau1/r along the
wheel direction (cos(psi + beta), sin(psi + beta)) at F, whose velocity along the
wheel is v1 / cos(beta); hence B = diag[1/(r cos beta), 1], the paper's B(q), and
B1 = diag[c (1 - curv d)/(cos theta cos beta), 1]. Chain length 3: z2, z3, z4.

Its law is the one ``derive/backstepping.py`` and ``derive/step4.py`` derive today
(``tests/test_vehicles_car.py`` shows every object numerically equal).
"""

from __future__ import annotations

import sympy as sp

from derive.pipeline.vehicle import Vehicle
from derive.vehicles._car import (
    beta,
    car,
    front_point,
    psi,
    r,
    steering_power,
    tau1,
    world_velocity,
)


def actuator_power() -> sp.Expr:
    """Virtual power: tau1/r along the front wheel at F, tau2 on the steering joint."""
    wheel = sp.Matrix([sp.cos(psi + beta), sp.sin(psi + beta)])
    return tau1 / r * (world_velocity(front_point()).T * wheel)[0] + steering_power()


def front_drive_car() -> Vehicle:
    """The paper's car: front-wheel drive and steering, unknown l and r."""
    return car("front_drive_car", "the paper's car: front wheel driven and steered",
               actuator_power())
