"""The vehicles the pipeline derives a law and a plant for: one module each.

Each module holds one function returning a :class:`derive.pipeline.vehicle.Vehicle`
(its states, fields, unknowns, dynamics and domain); ``derive.pipeline`` consumes
any of them. ``vehicle(name)`` looks one up; a fifth vehicle is a new module and a
line in :data:`VEHICLES` (docs/vehicles.md, "Adding a vehicle").

This package may import ``derive.pipeline`` and SymPy; nothing in ``runtime/``.
"""

from __future__ import annotations

from collections.abc import Callable

from derive.pipeline.vehicle import Vehicle
from derive.vehicles.car_trailer import car_trailer
from derive.vehicles.diff_drive import diff_drive
from derive.vehicles.front_drive_car import front_drive_car
from derive.vehicles.rear_drive_car import rear_drive_car

#: name -> the function returning the vehicle's description.
VEHICLES: dict[str, Callable[[], Vehicle]] = {
    "front_drive_car": front_drive_car,
    "rear_drive_car": rear_drive_car,
    "diff_drive": diff_drive,
    "car_trailer": car_trailer,
}


def vehicle(name: str) -> Vehicle:
    """The description of the vehicle ``name``; raises naming the known ones."""
    try:
        return VEHICLES[name]()
    except KeyError:
        raise ValueError(f"unknown vehicle {name!r}; known: {sorted(VEHICLES)}") from None
