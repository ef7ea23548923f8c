"""A user's track: closed = "auto", the CSV format, laps, the fit's deviation limit, and
Scenario.replace with a mapping for every section (docs/tracks.md)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from runtime.sim import load_scenario, paths, simulate
from runtime.sim.scenario import Scenario

ELLIPSE_A, ELLIPSE_B = 6.0, 4.0  # tightest radius b^2/a = 2.67 m


def _ellipse(n: int = 300, noise: float = 0.0) -> np.ndarray:
    """A closed circuit sampled as a survey is: the last point one spacing short of the
    first (no repeated point)."""
    u = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    pts = np.column_stack([ELLIPSE_A * np.cos(u), ELLIPSE_B * np.sin(u)])
    return pts + np.random.default_rng(3).normal(0.0, noise, pts.shape) if noise else pts


def _write(tmp_path, pts, header="x,y", extra=None) -> str:
    f = tmp_path / "track.csv"
    rows = [header] + [",".join(f"{v:.6f}" for v in (*p, *(extra[i] if extra is not None
                                                             else ()))) for i, p in
                       enumerate(pts)]
    f.write_text("\n".join(rows) + "\n")
    return f


def _toml(tmp_path, csv_name: str, path_extra: str = "", integration: str = "laps = 1"):
    f = tmp_path / "lap.toml"
    f.write_text(f"""name = "lap"
[path]
type = "csv"
file = "{csv_name}"
{path_extra}
[speed]
v = 3.0
[initial]
q = [15.0, 0.2, 0.0, 0.0]   # half way round: the lap crosses where the file starts
[integration]
{integration}
""")
    return f


def test_closed_auto_circuit_laps_once(tmp_path):
    """The issue's case: the last point one spacing from the first, `closed` left out,
    `laps = 1`: the path closes (and says why), the run lasts one lap at 3 m/s and
    completes instead of ending with end_of_path."""
    _write(tmp_path, _ellipse())
    sc = load_scenario(_toml(tmp_path, "track.csv"))
    path = sc.path.path
    info = sc.path.describe()
    assert path.closed and info["closed_why"].startswith("closed (auto): the ends are")
    assert sc.integration.t_final == pytest.approx(path.length / 3.0, rel=1e-12)
    res = simulate(sc)
    assert res.status.value == "completed", res.reason
    s = res["s"]
    # One lap of the reference; the robot, starting from rest, a few decimetres behind it.
    assert 0.98 * path.length < s[-1] - s[0] < path.length
    assert s[-1] > path.length  # past the file's first point: the loop is closed
    assert np.max(np.abs(res["d"][res.t > 0.5 * res.t[-1]])) < 0.02
    summary = res.summary()
    assert summary["path"]["closed"] is True and "auto" in summary["path"]["closed_why"]
    json.dumps(summary)  # what summary.json writes


def test_closed_auto_keeps_an_open_path_open_and_says_why():
    u = np.linspace(0.0, 1.9 * np.pi, 200)  # a near-circle whose ends are far apart
    far = paths.SplinePath(np.column_stack([5 * np.cos(u), 5 * np.sin(u)]))
    assert not far.closed and "more than 3" in far.describe()["closed_why"]
    # A hairpin whose ends come within one spacing but head back: open.
    t = np.linspace(0.0, 1.0, 120)
    leg = np.column_stack([10 * t, np.zeros_like(t)])
    turn = np.column_stack([10 + 2 * np.sin(np.linspace(0, np.pi, 40)),
                            2 - 2 * np.cos(np.linspace(0, np.pi, 40))])[1:-1]
    back = np.column_stack([10 * t[::-1], np.full_like(t, 4.0)])
    back[-1] = (0.0, 0.09)  # the last point within a spacing of the first
    hairpin = paths.SplinePath(np.vstack([leg, turn, back]), smoothing=0.2, min_radius=0.01,
                               max_deviation=None)
    assert not hairpin.closed and "heads" in hairpin.describe()["closed_why"]


def test_csv_format_width_and_extra_columns(tmp_path):
    """The TUM race-track header (commented), width columns used, others ignored."""
    pts = _ellipse()
    widths = [(1.5, 1.2, 7.0)] * len(pts)  # right, left, and a speed column
    f = _write(tmp_path, pts, header="# x_m,y_m,w_tr_right_m,w_tr_left_m,v_ms", extra=widths)
    track = paths.read_track_csv(f)
    np.testing.assert_allclose(track.points, pts, atol=1e-6)
    np.testing.assert_allclose(track.half_width, 1.2)
    assert track.columns == {"x": "x_m", "y": "y_m", "width": ["w_tr_right_m", "w_tr_left_m"]}
    assert track.ignored == ("v_ms",)
    p = paths.SplinePath.from_csv(f, scale=2.0)
    d = p.describe()
    assert d["csv"]["columns_ignored"] == ["v_ms"]
    # half the half-width, scaled with the points
    assert d["deviation_limit"] == pytest.approx(0.5 * 1.2 * 2.0)
    assert "half-width" in d["deviation_limit_why"]
    (tmp_path / "bad.csv").write_text("x,y,width\n0,0,1\n1,0,-2\n")
    with pytest.raises(ValueError, match=r"bad\.csv:3: the track width must be"):
        paths.read_track_csv(tmp_path / "bad.csv")


def test_deviation_limit_refuses_and_names_a_smoothing_that_keeps_it():
    """A track scaled down so that the default smoothing moves the line by more than 5 %
    of its tightest radius: refused, naming the point and a smoothing that keeps it."""
    pts = paths.sample_track(600, 12.0, seed=7, noise=0.01)
    with pytest.raises(ValueError) as err:
        paths.SplinePath(pts, closed=True, smoothing=1.0, min_radius=0.1)
    msg = str(err.value)
    assert "the fitted line leaves the points by" in msg and "at point" in msg
    keep = float(msg.split("smoothing <= ")[1].split(" m keeps it")[0])
    assert 0 < keep < 1.0
    ok = paths.SplinePath(pts, closed=True, smoothing=keep * 0.999, min_radius=0.1)
    assert ok.describe()["fit_deviation_max"] <= ok.describe()["deviation_limit"]
    # An explicit limit or none
    paths.SplinePath(pts, closed=True, smoothing=1.0, min_radius=0.1, max_deviation=None)
    with pytest.raises(ValueError, match="max_deviation=-1"):
        paths.SplinePath(pts, closed=True, max_deviation=-1)


def test_laps_needs_a_closed_path_and_excludes_t_final():
    sc = Scenario.paper()
    two = sc.replace(integration=dict(laps=2))
    assert two.integration.t_final == pytest.approx(2 * 2 * math.pi * 5.0 / 3.0)
    assert two.integration.to_dict()["laps"] == 2
    with pytest.raises(ValueError, match="give one of them"):
        sc.replace(integration=dict(laps=1, t_final=3.0))
    with pytest.raises(ValueError, match="the path is not closed"):
        sc.replace(path=dict(type="line"), controller=dict(R=1000.0),
                   integration=dict(laps=1))
    # A horizon in laps follows a new speed.
    assert two.replace(speed=dict(v=1.5)).integration.t_final == pytest.approx(
        2 * two.integration.t_final)


def test_replace_takes_a_mapping_for_every_section():
    sc = Scenario.paper()
    new = sc.replace(initial=dict(q=[0.0, 0.5, 0.0, 0.0]), speed=dict(v=2.0),
                     robot=dict(m=1.5), controller=dict(k2=2.0), path=dict(radius=8.0),
                     friction=dict(coulomb=[0.1, 0.0]), integration=dict(t_final=1.0))
    assert new.initial.q == (0.0, 0.5, 0.0, 0.0) and new.speed.v == 2.0
    assert new.robot.m == 1.5 and new.controller.k2 == 2.0 and new.path.path.R == 8.0
    assert new.controller.R == 8.0  # follows the path, as the TOML loader does
    assert new.friction.coulomb == (0.1, 0.0)
    with pytest.raises(ValueError, match=r"speed: .*the fields are"):
        sc.replace(speed=dict(w=1.0))


def test_summary_of_a_cvodes_run_has_only_its_integrator_fields():
    res = simulate(Scenario.paper(t_final=1.0))
    s = res.summary()
    assert "dt" not in s
    assert not {"step", "step_value", "rk4_dt_limit", "step_limit"} & set(s["stiffness"])
    assert {"solve_s", "refine_peaks_s", "simulate_s"} <= set(s["timing"])
