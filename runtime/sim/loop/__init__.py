"""Closed-loop simulation: the true robot under the controller, fixed-step RK4.

World frame (the reference, :data:`Frame.WORLD`): state ``(x, y, psi, beta, v1,
v2, bhat, chat)``.  At every controller evaluation the pose is projected on the
path (warm-started at the previous step's ``s``) to measure ``(s, d, theta)``,
as a real robot would, and the curvature and its derivatives are sampled at
``s``.  Path frame (:data:`Frame.PATH`, the cross-check): model (1) integrated
directly in ``(s, d, theta, beta, v1, v2)``.

Modes:

* continuous -- the controller at every RK4 stage (``Ts = 0``); the estimates
  are RK4 states driven by ``est_dot`` and clamped onto ``[1/l_max, 1/l_min] x
  [1/r_max, 1/r_min]`` after each step.  The estimates fed to the controller at
  the intermediate stages are clamped too: the update laws (10), (14) only cut
  the drive *at* a bound, so a stage state can overshoot it by O(dt), and the
  guarded law refuses estimates outside the intervals.
* sampled -- the controller every ``Ts`` with ``Ts`` as input: torques held
  (zero-order hold), estimates advanced by the controller's ``est_next``; the
  plant integrated by RK4 with the finer step ``dt``.

The loop is Python driving compiled code: the controller's guarded kernel
(:meth:`runtime.control.Controller.kernel`) and the plant's
(:class:`runtime.sim.plant.Plant`), bound once to preallocated arrays that are
read and written through memoryviews (Python floats, no allocation per call).
The plant reads the torques directly from the controller's output array.

A run stops, never continues silently, when the controller refuses the state
(``DomainError``), the law overflows, or the pose has no path coordinates; the
result records the status and the reason.

Private modules: ``_run`` (:func:`simulate` and the run object), ``_continuous``
and ``_sampled`` (the two loops, mixins of the run object), ``_common`` (channels,
recorder, :func:`world_pose`, :func:`uncertainty`), ``_diagnostics``
(:func:`stiffness`, :func:`frame_agreement`).  May import ``runtime.control`` and
the rest of ``runtime.sim`` (plant, geometry, paths, scenario, result).
"""

from runtime.sim.loop._common import (
    CHANNELS,
    END_MARGIN,
    RK4_STABILITY,
    Disturbance,
    uncertainty,
    world_pose,
)
from runtime.sim.loop._diagnostics import frame_agreement, stiffness
from runtime.sim.loop._run import simulate

__all__ = ["CHANNELS", "END_MARGIN", "RK4_STABILITY", "Disturbance", "frame_agreement",
           "simulate", "stiffness", "uncertainty", "world_pose"]
