"""The simulation's fast scalar geometry (runtime/sim/geometry.py) against runtime.sim.paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime.sim import paths
from runtime.sim.geometry import JetTable, NonFinitePose, fast_geometry

PATHS = {
    "circle_ccw": paths.Circle(5.0),
    "circle_cw_offset": paths.Circle(3.0, (1.0, -2.0), ccw=False),
    "line": paths.StraightLine((1.0, 2.0), 0.4),
    "sinusoidal": paths.SinusoidalCurvature(0.15, 15.0, (0.5, 0.0), 0.2),
    "waypoints": paths.WaypointPath([[0, 0], [8, 3], [16, -2], [24, 4], [32, 0], [40, 2]]),
}

# Position and heading are exact to rounding in every fast path (closed form, or
# Taylor to 5th/4th order over |delta| <= 0.5 mm); s is compared relative to the
# path's extent.  curv''' of a JetTable is a first-order Taylor value: error
# <= 0.5 mm * max|curv''''| (~1e-4 for the waypoint spline, whose curv''' also
# jumps at the knots).
TOL_POSE = 1e-11
TOL_CURV = (1e-13, 1e-10, 1e-6, 5e-4)


def _poses(path, rng, n=200):
    L = path.length if math.isfinite(path.length) else 60.0
    for _ in range(n):
        s0 = rng.uniform(0.3, L - 0.3)
        d0 = rng.uniform(-0.6, 0.6) * min(path.R, 2.0)
        nx, ny = path.normal(s0)
        qx, qy = path.position(s0)
        psi = float(path.heading(s0)) + rng.uniform(-1.2, 1.2)
        yield s0, float(qx + d0 * nx), float(qy + d0 * ny), psi


@pytest.mark.parametrize("name", PATHS)
def test_fast_projection_and_curvature_equal_exact(name):
    path = PATHS[name]
    geo = fast_geometry(path)
    rng = np.random.default_rng(11)
    for s0, x, y, psi in _poses(path, rng):
        guess = s0 + rng.uniform(-0.02, 0.02)  # warm start as in the closed loop
        exact = path.project(x, y, psi, guess)
        fast = geo.project(x, y, psi, guess)
        assert abs(fast[0] - exact[0]) <= TOL_POSE * max(1.0, abs(exact[0]))
        assert abs(fast[1] - exact[1]) <= TOL_POSE
        assert abs(math.remainder(fast[2] - exact[2], 2 * math.pi)) <= TOL_POSE
        k_exact = [float(k) for k in path.curvature(fast[0])]
        for k_f, k_e, tol in zip(geo.curvature(fast[0]), k_exact, TOL_CURV, strict=True):
            assert abs(k_f - k_e) <= tol, (name, k_f, k_e)


def test_constant_curvature_flags():
    assert fast_geometry(PATHS["circle_ccw"]).constant == (0.2, 0.0, 0.0, 0.0)
    assert fast_geometry(PATHS["circle_cw_offset"]).constant == (-1 / 3.0, 0.0, 0.0, 0.0)
    assert fast_geometry(PATHS["line"]).constant == (0.0, 0.0, 0.0, 0.0)
    assert fast_geometry(PATHS["waypoints"]).constant is None


def test_circle_unwraps_s_around_the_guess():
    geo = fast_geometry(PATHS["circle_ccw"])
    L = PATHS["circle_ccw"].length
    s, d, theta = geo.project(4.0, 0.0, math.pi / 2, 3 * L - 0.01)
    assert s == pytest.approx(3 * L) and d == pytest.approx(1.0)


@pytest.mark.parametrize("name", PATHS)
def test_outside_the_tube_raises(name):
    path = PATHS[name]
    geo = fast_geometry(path)
    if not math.isfinite(path.R):
        pytest.skip("no tube around an unbounded line")
    s0 = 1.0
    nx, ny = path.normal(s0)
    qx, qy = path.position(s0)
    # Away from the centre of curvature (N points to it where curv > 0).
    far = 1.5 * path.R * (1.0 if float(path.curvature(s0)[0]) >= 0 else -1.0)
    with pytest.raises(paths.PathProjectionError):
        geo.project(float(qx - far * nx), float(qy - far * ny), 0.0, s0)


def test_non_finite_pose_is_reported():
    for name in ("circle_ccw", "line", "waypoints"):
        with pytest.raises(NonFinitePose):
            fast_geometry(PATHS[name]).project(math.nan, 0.0, 0.0, 1.0)


def test_jet_table_ends_of_an_open_path():
    path = PATHS["waypoints"]
    table = JetTable(path)
    with pytest.raises(paths.PathProjectionError, match="beyond"):
        table.curvature(path.length + 0.01)
    with pytest.raises(paths.PathProjectionError, match="beyond"):
        table.curvature(-0.01)
    # A pose past the last waypoint has no closest point inside the path.
    qx, qy = path.position(path.length)
    phi = float(path.heading(path.length))
    with pytest.raises(paths.PathProjectionError):
        table.project(float(qx + 0.5 * math.cos(phi)), float(qy + 0.5 * math.sin(phi)), phi,
                      path.length - 0.1)
