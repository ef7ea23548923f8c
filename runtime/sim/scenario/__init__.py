"""Simulation scenarios: frozen dataclasses and the TOML loader.

A :class:`Scenario` holds everything one closed-loop run needs: the reference
path, the speed profile ``v1*(t)``, the initial state, the true robot
(:class:`runtime.sim.plant.RobotParams`, hidden from the controller), the
controller's parameters and ``h`` choice, the integration settings and the
optional non-parametric uncertainty (torque disturbance, friction).

:func:`load_scenario` reads a TOML file (see ``scenarios/*.toml`` and
``docs/simulation.md``); every unknown key and every invalid value raises a
``ValueError`` that names the key (``integration.dt``) and the allowed values
or range.

Private modules: ``_validate`` (the checks every section uses), ``_path`` (the
``[path]`` section), ``_integration`` (``[integration]``), ``_sections`` (speed, initial state,
uncertainty), ``_scenario`` (:class:`Scenario` and its cross-section checks),
``_noise`` (``[noise]``, ``[saturation]``), ``_toml`` (the file and dict forms).
May import: ``runtime.control.params``, ``runtime.sim.paths`` and ``runtime.sim.plant``.
"""

from runtime.sim.scenario._integration import Frame, Integration, Mode, Solver
from runtime.sim.scenario._noise import MeasurementNoise, Saturation
from runtime.sim.scenario._path import PathKind, PathSpec
from runtime.sim.scenario._scenario import Scenario
from runtime.sim.scenario._sections import (
    Friction,
    InitialState,
    SpeedKind,
    SpeedProfile,
    TorqueDisturbance,
)
from runtime.sim.scenario._toml import LARGE_R, load_scenario, scenario_from_dict

__all__ = ["LARGE_R", "Frame", "Friction", "InitialState", "Integration", "MeasurementNoise",
           "Mode", "PathKind", "Saturation",
           "PathSpec", "Scenario", "Solver", "SpeedKind", "SpeedProfile", "TorqueDisturbance",
           "load_scenario", "scenario_from_dict"]
