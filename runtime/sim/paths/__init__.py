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
:class:`SinusoidalCurvature`, :class:`WaypointPath` (a quintic through a few
waypoints), :class:`SplinePath` (a user's centre line from x, y points or a CSV file:
a smoothing quintic spline, open or closed; the CSV format in ``_csv``, the open/closed
decision and the deviation limit in ``_fitcheck``) on :class:`TabulatedPath` (a path given
by Frenet jets at uniform arc length).  A path of one's own subclasses :class:`Path`
(the interface is documented in ``_base``).  One private module per
path kind (``_circle``, ``_line``, ``_sinusoidal``, ``_waypoints``), the interface
in ``_base``, the projection in ``_projection``, the quintic spline in ``_spline``,
the Taylor-series arithmetic in ``_jet``, the quadrature and angle helpers in
``_common`` and :func:`sample_track` (a closed test track as points) in ``_sample``;
the public names are all here.

May import: numpy and scipy (the spline fit) only (no other part of ``runtime``).
"""

from runtime.sim.paths._base import Path
from runtime.sim.paths._circle import Circle
from runtime.sim.paths._common import wrap_angle
from runtime.sim.paths._csv import TrackCsv, read_points_csv, read_track_csv
from runtime.sim.paths._line import StraightLine
from runtime.sim.paths._projection import PROJECTION_TOL, PathProjectionError
from runtime.sim.paths._sample import sample_track
from runtime.sim.paths._sinusoidal import SinusoidalCurvature
from runtime.sim.paths._splinepath import SplinePath
from runtime.sim.paths._table import TabulatedPath
from runtime.sim.paths._waypoints import WaypointPath

__all__ = ["PROJECTION_TOL", "Circle", "Path", "PathProjectionError", "SinusoidalCurvature",
           "SplinePath", "StraightLine", "TabulatedPath", "TrackCsv", "WaypointPath",
           "read_points_csv", "read_track_csv", "sample_track", "wrap_angle"]
