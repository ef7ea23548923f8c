"""Reference paths (C) of Section II: Frenet geometry and projection of a pose.

A path gives, at arc length ``s``, the point ``Q(s)``, the tangent angle
``heading(s)`` of ``T(s)``, the curvature ``curv(s)`` with its first three
derivatives in ``s`` (the controller differentiates ``curv(q1)``), and
``project(x, y, psi) -> (s, d, theta)``: the paper's path coordinates of the
robot, ``d`` being the coordinate of P along the left normal ``N(s)`` (``T``
turned by +90 degrees) and ``theta = psi - heading(s)`` wrapped into (-pi, pi].
They are defined while P is closer than ``R = 1/max|curv|`` to the path; farther
away :class:`PathProjectionError` is raised.

Paths: :class:`Circle` (Section V), :class:`StraightLine`,
:class:`SinusoidalCurvature` and :class:`WaypointPath`.  One private module per
path kind (``_circle``, ``_line``, ``_sinusoidal``, ``_waypoints``), the interface
in ``_base``, the projection in ``_projection``, the quintic spline in ``_spline``,
the Taylor-series arithmetic in ``_jet`` and the quadrature and angle helpers in
``_common``; the public names are all here.

May import: numpy only (no other part of ``runtime``).
"""

from runtime.sim.paths._base import Path
from runtime.sim.paths._circle import Circle
from runtime.sim.paths._common import wrap_angle
from runtime.sim.paths._line import StraightLine
from runtime.sim.paths._projection import PROJECTION_TOL, PathProjectionError
from runtime.sim.paths._sinusoidal import SinusoidalCurvature
from runtime.sim.paths._waypoints import WaypointPath

__all__ = ["PROJECTION_TOL", "Circle", "Path", "PathProjectionError", "SinusoidalCurvature",
           "StraightLine", "WaypointPath", "wrap_angle"]
