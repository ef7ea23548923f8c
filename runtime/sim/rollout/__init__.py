"""The compiled closed-loop rollout: a whole fixed-step trajectory in one C call.

``generated/nhtrack_rollout.c`` (from ``derive/rollout.py``) holds one RK4 step
of the true robot in the path frame (``plant_path``) under the controller, in
two schemes:

* :attr:`Scheme.ZOH` (sampled data, a robot with a 1/dt control rate): the
  controller runs once per step with ``Ts = dt``, the torques are held over the
  step, the estimates advance by ``est_next`` (update law plus projection);
* :attr:`Scheme.CONTINUOUS`: the controller at every RK4 stage (``Ts = 0``), the
  estimates integrated in the RK4 state and clamped onto their sets after the
  step.  The robust term makes this loop stiff (gain ``chi^2 / delta2`` inside
  its boundary layer): on the paper's scenario RK4 diverges at dt = 1 ms and
  needs dt <= 1e-4 s (``docs/performance.md``).

A hand-written C loop (``runtime/sim/rollout/csrc/nhtrack_rollout_driver.c``) calls the
step function with preallocated arrays: the step of state k writes state k+1
directly into the trajectory, and the loop stops at the first state outside the
controller's domain (reported by margin name and time) or at the first
non-finite result, never returning NaN silently.

The controller sees :class:`runtime.control.params.ControllerParams` only; the true robot
(:class:`runtime.sim.plant.RobotParams`) enters the plant alone.  The path is the
closed-form curvature family of the generated step,
``curv(s) = k0 + a sin(2 pi s / wavelength)`` (:class:`CurvatureFamily`), which
covers :class:`~runtime.sim.paths.Circle`, :class:`~runtime.sim.paths.StraightLine`
and :class:`~runtime.sim.paths.SinusoidalCurvature`.

Private modules: ``_case`` (:class:`Scheme`, :class:`CurvatureFamily`,
:class:`RolloutCase`), ``_result`` (:class:`RolloutResult`, :class:`DomainExit`,
:class:`Workspace`), ``_driver`` (the compiled library and its Python fall-back),
``_runner`` (:class:`CompiledRollout`, :func:`rollout`).  May import
``runtime.control``, ``runtime.sim.paths``, ``runtime.sim.plant`` and (for
:meth:`RolloutCase.from_scenario`) ``runtime.sim.scenario``.
"""

from runtime.sim.rollout._case import STATE, CurvatureFamily, RolloutCase, Scheme
from runtime.sim.rollout._driver import DRIVER_SOURCE, ROLLOUT_SOURCE, load_driver, rollout_sources
from runtime.sim.rollout._result import DomainExit, RolloutResult, Workspace
from runtime.sim.rollout._runner import CompiledRollout, rollout

__all__ = ["DRIVER_SOURCE", "ROLLOUT_SOURCE", "STATE", "CompiledRollout", "CurvatureFamily",
           "DomainExit", "RolloutCase", "RolloutResult", "Scheme", "Workspace", "load_driver",
           "rollout", "rollout_sources"]
