"""A user's own path: the Path interface, SplinePath from x, y points / CSV, the table,
closed loops and laps, the branch kept where the path comes back near itself, TOML,
the compiled rollout and Monte Carlo (issue 15)."""

from __future__ import annotations

import dataclasses
import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from runtime import ControllerParams
from runtime.sim import paths, simulate
from runtime.sim.geometry import fast_geometry
from runtime.sim.rollout import CompiledRollout, CurvatureTable, RolloutCase, Scheme
from runtime.sim.scenario import Frame, Mode, Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]
TRACK = ROOT / "examples" / "data" / "track.csv"


@pytest.fixture(scope="module")
def track():
    return paths.SplinePath.from_csv(TRACK, closed=True)


def test_csv_track_is_a_smooth_closed_path(track):
    d = track.describe()
    assert track.closed and d["points"] == 2400 and 255 < track.length < 265
    # The shipped track keeps a radius of 3-5 m after smoothing 1 cm of survey noise.
    assert 3.0 < track.R < 5.0
    # curv''' is bounded by the smoothing (1 m); interpolating the noise would give ~1e6.
    assert d["max_abs_curv"][3] < 1.0
    assert d["fit_deviation_rms"] < 0.02 and d["fit_deviation_max"] < 0.15


def test_table_geometry_is_consistent(track):
    """Position, heading and the curvature derivatives agree with each other (finite
    differences), the points of the fitted spline lie on the table path."""
    rng = np.random.default_rng(3)
    s = rng.uniform(0.0, track.length, 500)
    h = 1e-5
    (x1, y1), (x0, y0) = track.position(s + h), track.position(s - h)
    assert np.max(np.abs(np.hypot(x1 - x0, y1 - y0) / (2 * h) - 1)) < 1e-7
    ang = np.arctan2(y1 - y0, x1 - x0) - track.heading(s)
    assert np.max(np.abs(np.remainder(ang + np.pi, 2 * np.pi) - np.pi)) < 1e-7
    k, kp, km = track.curvature(s), track.curvature(s + h), track.curvature(s - h)
    for i in range(3):
        assert np.max(np.abs((kp[i] - km[i]) / (2 * h) - k[i + 1])) < 1e-6
    u = rng.uniform(0.0, track._fit.U, 100)
    for x, y in track._fit(u):
        assert abs(track.project(x, y, 0.0)[1]) < 1e-10


def test_closed_path_laps_unwrap_s(track):
    geo = fast_geometry(track)
    s0 = 10.0
    x, y = (float(v) for v in track.position(s0))
    psi = float(track.heading(s0))
    for lap in range(3):
        s, d, th = geo.project(x, y, psi, s0 + lap * track.length + 0.01)
        assert s == pytest.approx(s0 + lap * track.length, abs=1e-9)
        assert abs(d) < 1e-10 and abs(th) < 1e-9
        assert float(track.heading(s)) == pytest.approx(psi + 2 * math.pi * lap, abs=1e-9)


def test_projection_keeps_its_branch_where_the_path_crosses_itself():
    """A figure eight: at the crossing the closest point is on both branches; warm
    started at the previous s, the projection follows the branch it is on."""
    t = np.linspace(0.0, 2 * np.pi, 800, endpoint=False)
    eight = paths.SplinePath(np.column_stack([30 * np.sin(t), 15 * np.sin(2 * t)]),
                             closed=True)
    geo = fast_geometry(eight)
    s_prev = eight.length / 2 - 3.0  # 3 m before the second pass through the crossing
    for s_true in np.arange(s_prev + 0.05, s_prev + 6.0, 0.05):
        x, y = (float(v) for v in eight.position(s_true))
        nx, ny = (float(v) for v in eight.normal(s_true))
        s, d, _ = geo.project(x + 0.3 * nx, y + 0.3 * ny, float(eight.heading(s_true)), s_prev)
        assert s == pytest.approx(s_true, abs=1e-8) and d == pytest.approx(0.3, abs=1e-8)
        s_prev = s


def test_5000_point_path_builds_small_and_7_km_table_stays_small():
    tracemalloc.start()
    p = paths.SplinePath(paths.sample_track(5000, 40.0), closed=True)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 100e6 and p.closed
    long = paths.SplinePath(paths.sample_track(5000, 1080.0), closed=True, min_radius=0.5,
                           # a table size: 5,000 points 1.4 m apart on a 1 m bend leave
                           # the fit 0.5 m off at the dent, beyond the default limit
                           max_deviation=None)
    assert 6500 < long.length < 7500 and long.nbytes < 200e6


def test_radius_check_and_bad_points():
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    with pytest.raises(ValueError, match=r"curvature radius drops to 0.8\d* m .* below "
                                         r"min_radius = 1 m: increase smoothing"):
        paths.SplinePath(np.column_stack([0.8 * np.cos(t), 0.8 * np.sin(t)]), closed=True,
                         smoothing=0.02)
    with pytest.raises(ValueError, match="at least 6"):
        paths.SplinePath([[0, 0], [1, 0], [2, 0]])


def test_csv_reader_header_and_errors(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("# comment\nid,y,x\n1,0.0,1.5\n2,1.0,2.5\n")
    np.testing.assert_array_equal(paths.read_points_csv(f), [[1.5, 0.0], [2.5, 1.0]])
    f.write_text("1,2\n3,abc\n")
    with pytest.raises(ValueError, match=r"p\.csv:2: expected numbers x, y"):
        paths.read_points_csv(f)


def test_toml_csv_path_relative_to_the_file(tmp_path):
    sc = load_scenario(ROOT / "scenarios" / "csv_track.toml")
    assert isinstance(sc.path.path, paths.SplinePath) and sc.path.path.closed
    assert sc.controller.R == pytest.approx(sc.path.path.R)
    text = (ROOT / "scenarios" / "csv_track.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("../examples/data/track.csv", "nope.csv"))
    with pytest.raises(ValueError, match=r"path\.file = 'nope\.csv': no such file"):
        load_scenario(bad)
    scaled = tmp_path / "scaled.toml"
    scaled.write_text(text.replace('file = "../examples/data/track.csv"',
                                   f'file = "{TRACK}"\nscale = 0.5'))
    sc2 = load_scenario(scaled)  # an absolute file name works too
    assert sc2.path.path.length == pytest.approx(sc.path.path.length / 2, rel=1e-3)


class Ellipse(paths.Path):
    """A path of one's own: only the required methods (closest_point from the base)."""

    def __init__(self, a: float, b: float, n: int = 20001):
        self.a, self.b = a, b
        t = np.linspace(0.0, 2 * np.pi, n)
        sp = np.hypot(a * np.sin(t), b * np.cos(t))
        self._t = t
        self._s = np.concatenate([[0.0], np.cumsum((sp[1:] + sp[:-1]) / 2 * np.diff(t))])

    @property
    def length(self):
        return float(self._s[-1])

    @property
    def closed(self):
        return True

    def _tt(self, s):
        return np.interp(np.mod(s, self.length), self._s, self._t)

    def position(self, s):
        t = self._tt(s)
        return self.a * np.cos(t), self.b * np.sin(t)

    def heading(self, s):
        s = np.asarray(s, dtype=float)
        t = self._tt(s)
        return np.unwrap(np.atleast_1d(np.arctan2(self.b * np.cos(t), -self.a * np.sin(t)))
                         ).reshape(s.shape) + 2 * np.pi * np.floor(s / self.length)

    def curvature(self, s):
        t = self._tt(s)
        a, b = self.a, self.b
        k = a * b / (a**2 * np.sin(t) ** 2 + b**2 * np.cos(t) ** 2) ** 1.5
        z = np.zeros_like(k)
        return k, z, z, z  # derivatives omitted: a sketch of the interface only


def test_own_path_object_in_simulate_and_rollout():
    sc = Scenario.paper(t_final=0.5).replace(path=Ellipse(12.0, 9.0))
    assert sc.controller.R == pytest.approx(sc.path.path.R)  # R follows the path
    res = simulate(sc.replace(initial=dataclasses.replace(sc.initial, q=(0.0, 0.5, 0.1, 0.0))))
    assert res.ok, res.reason
    case = RolloutCase.from_scenario(sc.replace(initial=dataclasses.replace(
        sc.initial, q=(0.0, 0.5, 0.1, 0.0))))
    assert isinstance(case.path, CurvatureTable)
    assert CompiledRollout().run(case).completed


def test_rollout_on_the_track_matches_the_python_loop(track):
    """The compiled rollout (table of interval polynomials) against the Python loop in
    the path frame on the same track: the same scheme, the curvature from the same
    table; a step that crosses a node extrapolates the polynomial over < 0.1 mm."""
    sc = Scenario.paper().replace(path=track)
    sc = sc.replace(initial=dataclasses.replace(sc.initial, q=(5.0, 0.5, 0.1, 0.0)),
                    integration=dict(t_final=1.0, dt=4e-5, frame=Frame.PATH,
                                     mode=Mode.CONTINUOUS, record_interval=4e-5,
                                     solver="rk4"))
    py = simulate(sc)
    case = RolloutCase.from_scenario(sc)
    assert case.scheme is Scheme.CONTINUOUS
    cr = CompiledRollout().run(case)
    assert py.ok and cr.completed
    for name in ("s", "d", "theta", "beta", "v1"):
        assert np.max(np.abs(py[name] - cr[name])) < 1e-9, name


def test_monte_carlo_on_a_user_path(track):
    from runtime.studies.montecarlo import run_batch, sample_cases

    c = dataclasses.replace(ControllerParams.paper(), R=track.R)
    base = RolloutCase(controller=c, robot=RolloutCase.paper().robot, path=track,
                       q0=(0.0, 0.3, 0.0, 0.0), v0=(0.0, 0.0), est0=(0.91, 2.0), v1_ref=3.0,
                       dt=1e-4, t_final=2.0, scheme=Scheme.CONTINUOUS)
    batch = run_batch(sample_cases(4, seed=2, base=base), progress=False)
    assert len(batch.summaries) == 4 and all(s.completed for s in batch.summaries)


# --- the reference integrator on a table path ------------------------------------------------


def test_table_circle_on_the_reference_matches_the_closed_form():
    """CVODES on a tabulated circle (the interval polynomials of runtime.sim.engine's
    table_jet) reproduces CVODES on the closed-form circle; a second table of another
    radius is not served the first one's cached model."""
    for radius in (5.0, 6.0):
        exact = Scenario.paper(t_final=3.0).replace(path=paths.Circle(radius))
        table = exact.replace(path=paths.TabulatedPath.from_path(paths.Circle(radius)))
        a, b = simulate(exact), simulate(table)
        assert a.ok and b.ok, (a.reason, b.reason)
        assert b.metadata["integrator"]["name"] == "cvodes"
        # The table's curvature is exact (1/radius, derivatives 0); the two runs differ
        # by CVODES' step sequences within rtol 1e-10: states by ~1e-9, the torques of
        # the stiff transient (gain chi^2/delta2 ~ 1e5) by up to ~1e-3 N m of 47-74.
        for name in ("d", "theta", "beta", "v1", "bhat", "chat"):
            assert np.max(np.abs(a[name] - b[name])) < 1e-7, (radius, name)
        late = a.t >= 1.0
        for name in ("tau1", "tau2"):
            assert np.max(np.abs(a[name] - b[name])) < 1e-2, (radius, name)
            assert np.max(np.abs(a[name][late] - b[name][late])) < 1e-5, (radius, name)


def test_track_on_the_reference_agrees_with_rk4_after_the_transient(track):
    """The CSV track runs on CVODES by default; after the transient it agrees with the
    compiled RK4 loop at 20 us (the figures of examples/follow_track.py); in the world
    frame (no CasADi projection for a table) it falls back to RK4 and says why."""
    sc = load_scenario(ROOT / "scenarios" / "csv_track.toml").replace(
        path=track, integration=dict(t_final=4.0))
    ref = simulate(sc)
    assert ref.ok and ref.metadata["integrator"]["name"] == "cvodes", ref.reason
    rk = CompiledRollout().run(RolloutCase.from_scenario(sc.replace(
        integration=dict(dt=2e-5, record_interval=None))))
    assert rk.completed
    # RK4's chatter in the transient (torques up to ~250 N m, the reference's 51) leaves
    # an offset in the states that decays: 1.4e-5 rad in beta at 2 s, ~2e-7 at 4 s.
    late = ref.t >= 3.0
    k = np.searchsorted(rk.t, ref.t[late] - 1e-12)
    for name in ("d", "theta", "beta", "v1"):
        assert np.max(np.abs(ref[name][late] - rk[name][k])) < 5e-6, name
    world = simulate(sc.replace(integration=dict(frame=Frame.WORLD, t_final=0.05)))
    assert world.metadata["integrator"]["name"] == "rk4"
    assert "path frame" in world.metadata["integrator"]["why"]


def test_open_table_path_ends_on_the_reference():
    """An open path from x, y points: the reference stops at its end (status
    end_of_path) as the RK4 loop does, at the same place."""
    phi = np.linspace(0.0, 1.5, 200)
    pts = np.column_stack([20.0 * np.cos(phi), 20.0 * np.sin(phi)])
    arc = paths.SplinePath(pts, closed=False, smoothing=0.5)
    sc = Scenario.paper(t_final=15.0).replace(path=arc)
    sc = sc.replace(initial=dataclasses.replace(sc.initial, q=(1.0, 0.2, 0.0, 0.0)))
    ref = simulate(sc)
    assert ref.metadata["integrator"]["name"] == "cvodes"
    assert ref.status.value == "end_of_path" and "end of the path" in ref.reason
    assert arc.length - 0.05 < ref["s"][-1] <= arc.length
    rk = simulate(sc.replace(integration=dict(solver="rk4", dt=2e-5)))
    assert rk.status.value == "end_of_path"
    assert abs(ref.t[-1] - rk.t[-1]) < 2e-3
