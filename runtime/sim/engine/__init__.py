"""The reference integrator of continuous-time runs: CVODES (and IDAS) on the closed loop.

The controller, the plant and the scenario's path, speed and forces are composed
into one CasADi SX right-hand side from the generated functions (:mod:`._model`,
with :mod:`._geometry` and :mod:`._terms`), parametric in the scenario's numbers, so
its form depends only on the model's *structure* (frame, law, path form, speed
profile kind, forces present).  Two backends integrate it with variable step and
order (BDF), the Jacobian by automatic differentiation, and error control by
``integration.rtol`` / ``integration.atol``:

* **compiled** (the default, :mod:`._compiled`): the closed loop, its Jacobian and
  its measured quantities generated to C once per structure, compiled with a C
  driver of SUNDIALS' CVODES and cached on disk like the controller's library; the
  numbers (and a table path's interval polynomials) are arguments;
* **casadi_sx** (:mod:`._casadi`): CasADi's ``integrator(..., 'cvodes' | 'idas')`` in
  its SX virtual machine, the numbers folded in; the fall-back without a compiler or
  SUNDIALS (after a RuntimeWarning, :mod:`._backends`) and the backend of IDAS.

The update laws' projection is the sliding (Filippov) form emitted by
``derive/step4.py``, so the right-hand side does not switch on a bound, which is
what makes the stiff robust term cheap for an implicit solver (20 s of Section V
in ~4000 steps).  :func:`run` samples the solution on the scenario's output grid
(``record_interval``), evaluates the guarded law there, detects domain exits (by
margin name) and solver failures (by SUNDIALS flag) and refines the torque
extrema below the grid (:mod:`._peaks`).

``runtime.sim.loop.simulate`` calls :func:`run` for continuous-time scenarios
(``integration.solver`` = ``cvodes`` by default, ``idas``); the fixed-step RK4
of the Python loop and the compiled rollout stay as cross-checks and for
sampled data.  Paths: circle, line, sinusoidal curvature (closed forms) and table
paths (CSV, ``SplinePath``, ``TabulatedPath``: their interval polynomials, path frame
only).  :func:`unsupported` says why a scenario is not covered (the waypoint path,
another ``Path`` subclass, a world-frame sinusoidal or table path, a Python
disturbance callable, ``[noise]``, ``[saturation]``).

Private modules: ``_model`` (the closed loop), ``_geometry`` (the path's terms),
``_terms`` (speed, forces), ``_solver`` (the backends' interface, failures),
``_compiled`` and ``_casadi`` (the backends), ``_backends`` (choosing one),
``_peaks`` (torque extrema), ``_run`` (:func:`run`).  :mod:`.convergence` is the
tolerance study (``python -m runtime.sim.engine.convergence``).  May import
``runtime.control`` and the rest of ``runtime.sim`` except ``loop``'s entry point
(``loop`` imports this package lazily).
"""

from runtime.sim.engine._backends import make_integrators
from runtime.sim.engine._casadi import CasadiIntegrators
from runtime.sim.engine._compiled import CompiledIntegrators
from runtime.sim.engine._model import (
    PATH_STATE,
    WORLD_STATE,
    ClosedLoop,
    Structure,
    Unsupported,
    closed_loop,
    unsupported,
)
from runtime.sim.engine._run import run
from runtime.sim.engine._solver import EngineBackend, Integrators, SolverFailure, Tolerances

__all__ = ["PATH_STATE", "WORLD_STATE", "CasadiIntegrators", "ClosedLoop", "CompiledIntegrators",
           "EngineBackend", "Integrators", "SolverFailure", "Structure", "Tolerances",
           "Unsupported", "closed_loop", "make_integrators", "run", "unsupported"]
