"""The paper's robot on a physics engine: a MuJoCo car written from ``RobotParams``.

- :mod:`._options` -- :class:`CarOptions` (friction, steering stop, physics step, where
  the weight sits, wheel masses, contact stiffness);
- :mod:`._mjcf` -- :func:`car_mjcf`, the MJCF text generated from the robot and the
  options, and :func:`mass_layout`, the masses and inertias of its bodies;
- :mod:`._model` -- :class:`MujocoCar`: the compiled model, placed, read as sensors
  would and stepped.

``mujoco`` (``pip install 'nhtrack[mujoco]'``) is imported only when a
:class:`MujocoCar` is built; without it that raises :class:`MujocoUnavailable`.
May import :mod:`runtime.sim.plant` (the robot's parameters) and numpy.
"""

from runtime.sim.mujoco_car._mjcf import MassLayout, car_mjcf, mass_layout
from runtime.sim.mujoco_car._model import MujocoCar, MujocoUnavailable, import_mujoco
from runtime.sim.mujoco_car._options import CarOptions, Integrator

__all__ = ["CarOptions", "Integrator", "MassLayout", "MujocoCar", "MujocoUnavailable",
           "car_mjcf", "import_mujoco", "mass_layout"]
