"""rear_drive_car: the car of Figure 1 with the drive torque on the rear wheels.

Same kinematics, inertia, bounds and domain as the paper's car
(``derive.vehicles._car``); the drive torque tau1 (the sum over the rear wheels,
through a differential) pushes P with tau1/r along the body direction (cos psi,
sin psi), and P moves along it at v1. Hence B = diag[1/r, 1] (no 1/cos(beta):
the driven wheels are not steered) and Step 4 differs from the paper's car in
B1 = diag[c (1 - curv d)/cos theta, 1] and in the regressor of the update law
(14), xi = u~1 tau1 (1 - curv d)/cos theta. Chain length 3.
"""

from __future__ import annotations

import sympy as sp

from derive.pipeline.vehicle import Vehicle
from derive.vehicles._car import car, psi, r, steering_power, tau1, world_velocity, x, y


def actuator_power() -> sp.Expr:
    """Virtual power: tau1/r along the body at P, tau2 on the steering joint."""
    body = sp.Matrix([sp.cos(psi), sp.sin(psi)])
    return tau1 / r * (world_velocity(sp.Matrix([x, y])).T * body)[0] + steering_power()


def rear_drive_car() -> Vehicle:
    """The car with rear-wheel drive, front steering, unknown l and r."""
    return car("rear_drive_car", "the car of Figure 1 with rear-wheel drive", actuator_power())
