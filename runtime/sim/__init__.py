"""The simulator: the true robot under the compiled controller, in closed loop.

- :mod:`.plant` -- the true robot (:class:`RobotParams`, hidden from the controller)
  and its compiled dynamics;
- :mod:`.paths` -- the reference paths and the projection of a pose on them;
  :mod:`.geometry` -- their fast scalar form for the loops;
- :mod:`.scenario` -- :class:`Scenario` and the TOML loader;
- :mod:`.loop` -- :func:`simulate`, the Python closed loop (world or path frame,
  continuous or sampled data);
- :mod:`.rollout` -- the compiled closed loop (a whole trajectory per C call;
  ``rollout/csrc/nhtrack_rollout_driver.c``);
- :mod:`.mujoco_car` -- the same robot as a MuJoCo model written from its parameters
  (tyre contact, friction, a steering stop; the optional extra ``nhtrack[mujoco]``,
  imported only when a car is built);
- :mod:`.hooks` -- measurement noise and actuator saturation around the law;
- :mod:`.result` -- :class:`SimResult`; :mod:`.figures` -- the paper's figures;
- :mod:`.cli` -- ``python -m runtime.sim`` and the ``nhtrack-sim`` script.

May import :mod:`runtime.control` (and numpy, casadi, tqdm, matplotlib); never
``runtime.studies`` or ``runtime.export`` (``tests/test_layout.py`` checks it).
The entry points are re-exported here; :mod:`.figures` (matplotlib) is not, so
that importing the simulator does not load a plotting backend.
"""

from runtime.sim.cli import main
from runtime.sim.hooks import HookedController, Hooks
from runtime.sim.loop import frame_agreement, simulate
from runtime.sim.plant import Plant, RobotParams
from runtime.sim.result import RunStatus, SimResult
from runtime.sim.rollout import CompiledRollout, RolloutCase, RolloutResult, Scheme
from runtime.sim.scenario import Frame, Mode, Scenario, load_scenario

__all__ = ["CompiledRollout", "Frame", "HookedController", "Hooks", "Mode", "Plant",
           "RobotParams", "RolloutCase", "RolloutResult", "RunStatus", "Scenario", "Scheme",
           "SimResult", "frame_agreement", "load_scenario", "main", "simulate"]
