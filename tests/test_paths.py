"""Geometry and projection of the reference paths (runtime/sim/paths/)."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime.sim import paths

WAYPOINTS = [(0.0, 0.0), (5.0, 1.0), (10.0, -1.0), (15.0, 3.0), (20.0, 0.0), (22.0, -4.0)]

PATHS = {
    "circle": paths.Circle(5.0),
    "circle_cw": paths.Circle(3.0, center=(1.0, -2.0), ccw=False),
    "line": paths.StraightLine((1.0, 2.0), 0.7, R=50.0),
    "sinusoid": paths.SinusoidalCurvature(0.2, 20.0),
    "sinusoid_shifted": paths.SinusoidalCurvature(-0.5, 7.0, origin=(3.0, -1.0), heading0=2.0),
    "waypoints": paths.WaypointPath(WAYPOINTS),
}


def s_range(path: paths.Path) -> tuple[float, float]:
    """A stretch of arc length to sample (the whole path if it is finite)."""
    return (0.0, path.length) if math.isfinite(path.length) else (-30.0, 60.0)


def sample_s(path: paths.Path, n: int, seed: int, margin: float = 0.0) -> np.ndarray:
    lo, hi = s_range(path)
    return np.random.default_rng(seed).uniform(lo + margin, hi - margin, size=n)


def away_from_knots(path: paths.Path, s: np.ndarray, gap: float) -> np.ndarray:
    """Drop samples near the waypoints, where curv''' of the spline jumps."""
    if not isinstance(path, paths.WaypointPath):
        return s
    knots = waypoint_s(path)
    return s[np.min(np.abs(s[:, None] - knots[None, :]), axis=1) > gap]


def waypoint_s(path: paths.WaypointPath) -> np.ndarray:
    """Arc length of each waypoint, by projecting it onto the path."""
    return np.array([path.project(x, y, 0.0)[0] for x, y in path.points])


def tangent_residual(path: paths.Path, x: float, y: float, s: float) -> float:
    qx, qy = path.position(s)
    phi = path.heading(s)
    return abs((x - qx) * math.cos(phi) + (y - qy) * math.sin(phi)) / max(1.0, math.hypot(x, y))


def pose_at(path: paths.Path, s: float, d: float, theta: float) -> tuple[float, float, float]:
    qx, qy = path.position(s)
    nx, ny = path.normal(s)
    return float(qx + d * nx), float(qy + d * ny), float(path.heading(s) + theta)


@pytest.mark.parametrize("name", PATHS)
def test_unit_speed_and_heading_from_position(name):
    """Arc-length parametrization: |dQ/ds| = 1 and the tangent angle is heading(s).
    Central differences with h = 1e-4: truncation ~h^2 |Q'''| / 6 < 1e-9."""
    path, h = PATHS[name], 1e-4
    s = sample_s(path, 200, seed=1, margin=2 * h)
    xp, yp = path.position(s + h)
    xm, ym = path.position(s - h)
    dx, dy = (xp - xm) / (2 * h), (yp - ym) / (2 * h)
    np.testing.assert_allclose(np.hypot(dx, dy), 1.0, atol=1e-8)
    np.testing.assert_allclose(paths.wrap_angle(np.arctan2(dy, dx) - path.heading(s)), 0.0,
                               atol=1e-8)


@pytest.mark.parametrize("name", PATHS)
def test_curvature_from_geometry(name):
    """curv = d(heading)/ds and curv = Q' x Q'' (unit speed), by finite differences."""
    path = PATHS[name]
    h = 1e-4
    s = away_from_knots(path, sample_s(path, 200, seed=2, margin=1e-2), 1e-2)
    curv = path.curvature(s)[0]
    fd_heading = (path.heading(s + h) - path.heading(s - h)) / (2 * h)
    np.testing.assert_allclose(fd_heading, curv, atol=1e-8)
    h = 1e-3  # second differences: rounding ~1e-16 |Q| / h^2, truncation ~h^2 |Q''''|
    (x0, y0), (xp, yp), (xm, ym) = (path.position(s), path.position(s + h),
                                    path.position(s - h))
    d1 = np.array([(xp - xm) / (2 * h), (yp - ym) / (2 * h)])
    d2 = np.array([(xp - 2 * x0 + xm) / h**2, (yp - 2 * y0 + ym) / h**2])
    np.testing.assert_allclose(d1[0] * d2[1] - d1[1] * d2[0], curv, atol=1e-6)


@pytest.mark.parametrize("name", PATHS)
def test_curvature_derivatives_by_finite_differences(name):
    """curv', curv'', curv''' agree with central differences of the lower derivative
    (h = 1e-5: truncation ~h^2 curv^(k+2) / 6, rounding ~1e-16 / h)."""
    path, h = PATHS[name], 1e-5
    s = away_from_knots(path, sample_s(path, 200, seed=3, margin=1e-2), 1e-3)
    plus, minus, here = path.curvature(s + h), path.curvature(s - h), path.curvature(s)
    for k in range(1, 4):
        fd = (plus[k - 1] - minus[k - 1]) / (2 * h)
        scale = 1.0 + np.max(np.abs(here[k]))
        np.testing.assert_allclose(fd, here[k], atol=1e-7 * scale, err_msg=f"curv^({k})")


@pytest.mark.parametrize("name", PATHS)
def test_projection_round_trip(name):
    path = PATHS[name]
    rng = np.random.default_rng(4)
    R = min(path.R, 20.0)
    for s in sample_s(path, 100, seed=5):
        d, theta = rng.uniform(-0.7, 0.7) * R, rng.uniform(-3.0, 3.0)
        x, y, psi = pose_at(path, s, d, theta)
        s_p, d_p, theta_p = path.project(x, y, psi, s_guess=s + rng.uniform(-0.05, 0.05) * R)
        assert s_p == pytest.approx(s, abs=1e-9)
        assert d_p == pytest.approx(d, abs=1e-9)
        assert theta_p == pytest.approx(theta, abs=1e-9)
        assert tangent_residual(path, x, y, s_p) < 1e-12


@pytest.mark.parametrize("name", PATHS)
def test_projection_without_guess(name):
    """Global search: poses close to the path (|d| < 0.25 R) come back exactly."""
    path = PATHS[name]
    rng = np.random.default_rng(6)
    for s in sample_s(path, 100, seed=7):
        d, theta = rng.uniform(-0.25, 0.25) * min(path.R, 20.0), rng.uniform(-3.0, 3.0)
        x, y, psi = pose_at(path, s, d, theta)
        s_p, d_p, theta_p = path.project(x, y, psi)
        if path.closed:
            s = s % path.length
        assert (s_p, d_p, theta_p) == pytest.approx((s, d, theta), abs=1e-9)
        assert tangent_residual(path, x, y, s_p) < 1e-12


def test_paper_initial_condition_on_circle():
    """Section V: q(0) = [0, 1, -0.7328, -0.041] on the ccw circle of radius 5 is P at
    (4, 0), i.e. 1 m inside the circle, with psi = pi/2 - 0.7328."""
    circle = paths.Circle(5.0)
    assert circle.project(4.0, 0.0, math.pi / 2 - 0.7328) == pytest.approx((0.0, 1.0, -0.7328))
    assert circle.curvature(0.0)[0] == pytest.approx(0.2)


def test_circle_s_is_periodic():
    circle = paths.Circle(5.0)
    x, y, psi = pose_at(circle, 1.0, 0.5, 0.1)
    s, _, _ = circle.project(x, y, psi)
    assert s == pytest.approx(1.0)
    s_next, _, _ = circle.project(x, y, psi, s_guess=1.0 + circle.length + 0.2)
    assert s_next == pytest.approx(1.0 + circle.length)
    x_l, y_l = circle.position(1.0 + 3 * circle.length)
    assert (x_l, y_l) == pytest.approx(circle.position(1.0))


@pytest.mark.parametrize("name,d", [("circle", 5.0), ("circle", -5.5), ("circle_cw", 3.0),
                                    ("line", 50.1), ("line", -60.0), ("sinusoid", 5.5),
                                    ("waypoints", None)])
def test_projection_error_farther_than_R(name, d):
    path = PATHS[name]
    if d is None:
        d = 1.2 * path.R
    s = 0.7 * s_range(path)[1]
    x, y, psi = pose_at(path, s, d, 0.0)
    with pytest.raises(paths.PathProjectionError) as info:
        path.project(x, y, psi, s_guess=s)
    assert isinstance(info.value, ValueError)
    assert info.value.R == path.R
    assert "R =" in str(info.value)


def test_straight_line_has_infinite_R_by_default():
    line = paths.StraightLine((0.0, 0.0), 0.3)
    assert line.R == math.inf
    x, y, psi = pose_at(line, 2.0, 1e6, 0.2)
    assert line.project(x, y, psi) == pytest.approx((2.0, 1e6, 0.2))


def test_sinusoid_position_against_adaptive_quadrature():
    path = PATHS["sinusoid_shifted"]
    mpmath.mp.dps = 30
    a, w = mpmath.mpf(path.amplitude), 2 * mpmath.pi / path.wavelength

    def heading(t):
        return path.heading0 + a / w * (1 - mpmath.cos(w * t))

    for s in (0.3, 3.5, 7.0, 24.9, -11.2):
        x = path.origin[0] + mpmath.quad(lambda t: mpmath.cos(heading(t)), [0, s])
        y = path.origin[1] + mpmath.quad(lambda t: mpmath.sin(heading(t)), [0, s])
        assert path.position(s) == pytest.approx((float(x), float(y)), abs=1e-13)


def test_waypoint_path_passes_through_waypoints():
    path = PATHS["waypoints"]
    s_k = waypoint_s(path)
    assert s_k[0] == 0.0 and s_k[-1] == pytest.approx(path.length, abs=1e-12)
    assert np.all(np.diff(s_k) > 0)
    x, y = path.position(s_k)
    np.testing.assert_allclose(np.column_stack([x, y]), WAYPOINTS, atol=1e-12)


def test_waypoint_path_curvature_continuous():
    """curv, curv', curv'' continuous across the waypoints; curv''' may jump."""
    path = PATHS["waypoints"]
    eps = 1e-7
    for s in waypoint_s(path)[1:-1]:
        left, right = path.curvature(s - eps), path.curvature(s + eps)
        for k in range(3):
            assert left[k] == pytest.approx(right[k], abs=1e-5), f"curv^({k}) at s={s}"


def test_waypoint_path_length_against_polyline():
    """Arc length (quadrature) against chord polygons: the polygon with n chords is
    short by ~ L curv^2 h^2 / 24, so Richardson's (4 L_2n - L_n) / 3 is O(h^4) ~ 1e-14."""
    path = PATHS["waypoints"]

    def polygon(n):
        x, y = path.position(np.linspace(0.0, path.length, n + 1))
        return np.sum(np.hypot(np.diff(x), np.diff(y)))

    assert (4 * polygon(40_000) - polygon(20_000)) / 3 == pytest.approx(path.length, rel=1e-12)


def test_waypoint_path_rejects_s_outside():
    path = PATHS["waypoints"]
    with pytest.raises(ValueError, match="outside"):
        path.position(path.length + 1.0)
    with pytest.raises(ValueError, match="outside"):
        path.curvature(-0.5)


def test_waypoint_projection_beyond_end():
    path = PATHS["waypoints"]
    x, y = path.position(path.length)
    phi = path.heading(path.length)
    with pytest.raises(paths.PathProjectionError, match="end"):
        path.project(x + math.cos(phi), y + math.sin(phi), 0.0)
    with pytest.raises(paths.PathProjectionError, match="start"):
        path.project(-1.0 * math.cos(path.heading(0.0)), -math.sin(path.heading(0.0)), 0.0)


@pytest.mark.parametrize("points,match", [
    ([(0, 0), (1, 1)], "at least 3"),
    ([(0, 0), (1, 1), (2, math.nan)], "finite"),
    ([(0, 0), (1, 1), (0, 0), (3, 1)], "coincide"),
    ([(0, 0), (1, 1), (1, 1)], "coincide"),
    ([0, 1, 2, 3], "shape"),
    ([(0, 0, 0), (1, 1, 1), (2, 0, 0)], "shape"),
    ([("a", 0), (1, 1), (2, 0)], "points"),
])
def test_waypoint_validation(points, match):
    with pytest.raises(ValueError, match=match):
        paths.WaypointPath(points)


@pytest.mark.parametrize("factory,match", [
    (lambda: paths.Circle(0.0), "radius"),
    (lambda: paths.Circle(math.inf), "radius"),
    (lambda: paths.Circle(1.0, center=(0.0, math.nan)), "center"),
    (lambda: paths.StraightLine((0.0, 0.0), math.nan), "heading"),
    (lambda: paths.StraightLine((0.0, 0.0), 0.0, R=0.0), "R"),
    (lambda: paths.SinusoidalCurvature(0.1, -1.0), "wavelength"),
    (lambda: paths.SinusoidalCurvature(math.nan, 1.0), "amplitude"),
    # a / w = 2.404825557695773 is the first zero of J0: the path closes on itself.
    (lambda: paths.SinusoidalCurvature(2.404825557695773, 2 * math.pi), "closes"),
])
def test_parameter_validation(factory, match):
    with pytest.raises(ValueError, match=match):
        factory()


def test_wrap_angle():
    assert paths.wrap_angle(math.pi) == math.pi
    assert paths.wrap_angle(-math.pi) == math.pi
    assert paths.wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from(sorted(PATHS)), s_frac=st.floats(0.0, 1.0),
       d_frac=st.floats(-0.7, 0.7), theta=st.floats(-math.pi + 1e-9, math.pi),
       guess_frac=st.floats(-0.05, 0.05))
def test_round_trip_property(name, s_frac, d_frac, theta, guess_frac):
    path = PATHS[name]
    lo, hi = s_range(path)
    s = lo + s_frac * (hi - lo)
    R = min(path.R, 20.0)
    d = d_frac * R
    x, y, psi = pose_at(path, s, d, theta)
    s_guess = min(max(s + guess_frac * R, lo), hi)
    s_p, d_p, theta_p = path.project(x, y, psi + 4 * math.pi, s_guess=s_guess)
    assert s_p == pytest.approx(s, abs=1e-9)
    assert d_p == pytest.approx(d, abs=1e-9)
    assert abs(paths.wrap_angle(theta_p - theta)) < 1e-9
    assert -math.pi < theta_p <= math.pi
    assert tangent_residual(path, x, y, s_p) < 1e-12


@settings(max_examples=100, deadline=None)
@given(name=st.sampled_from(sorted(PATHS)), s_frac=st.floats(0.0, 1.0),
       d_frac=st.floats(-0.25, 0.25))
def test_global_projection_is_closest(name, s_frac, d_frac):
    """Without a guess the result is a foot point at least as close as the constructed one."""
    path = PATHS[name]
    lo, hi = s_range(path)
    s = lo + s_frac * (hi - lo)
    d = d_frac * min(path.R, 20.0)
    x, y, psi = pose_at(path, s, d, 0.0)
    s_p, d_p, _ = path.project(x, y, psi)
    assert abs(d_p) <= abs(d) + 1e-9
    assert tangent_residual(path, x, y, s_p) < 1e-12
