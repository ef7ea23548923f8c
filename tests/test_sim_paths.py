"""The other example paths are tracked: straight line (h = identity), varying
curvature, waypoints; and an open path ends the run cleanly.

Horizons of 8 s at dt = 40 us (the examples use 20 us): the transients are over
by ~4 s, and on these paths chi stays ~10 after the transient, so 40 us is
within RK4's stability limit for the boundary layer (checked via the run's
stiffness estimate).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from runtime.sim.loop import simulate
from runtime.sim.result import RunStatus
from runtime.sim.scenario import PathSpec, load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def run(name: str, t_final: float = 8.0, dt: float = 4e-5):
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    res = simulate(sc.replace(integration=dict(t_final=t_final, dt=dt, record_interval=None)))
    assert res.status is RunStatus.COMPLETED, res.reason
    assert res.metadata["stiffness"]["resolved"], res.metadata["stiffness"]
    (b_l, b_u), (c_l, c_u) = res.metadata["estimate_bounds"]
    assert b_l <= res.extremum("bhat")[0] <= res.extremum("bhat")[1] <= b_u
    assert c_l <= res.extremum("chat")[0] <= res.extremum("chat")[1] <= c_u
    return res


def test_straight_line_identity_h_converges_to_the_line():
    """curv = 0: the projection intervals do not enter the steady state (no
    curvature term to adapt), so d, theta and v1 - v1* go to 0 itself (measured
    ~1e-8 at 8 s from d(0) = 1.5 m)."""
    res = run("straight_line")
    f = res.final()
    assert abs(f["d"]) < 1e-5 and abs(f["theta"]) < 1e-5 and abs(f["v1_error"]) < 1e-5
    assert abs(f["beta"]) < 1e-5


def test_sinusoidal_curvature_is_tracked():
    """curv(s) = 0.15 sin(2 pi s / 15): the ball is entered but the errors follow the
    curvature (measured |d| <= 1.1 cm, |theta| <= 3 mrad over 20 s after the
    transient); tolerances twice that.  The speed ramp 1 -> 2.5 m/s (2 s to 6 s) is
    followed with a lag (measured |v1 - v1*| <= 3 cm/s during the ramp, ~1 mm/s
    after it)."""
    res = run("sinusoidal")
    late = res.t >= 4.0
    assert np.max(np.abs(res["d"][late])) < 0.025
    assert np.max(np.abs(res["theta"][late])) < 0.01
    assert np.max(np.abs(res.v1_error[late])) < 0.06
    assert np.max(np.abs(res.v1_error[res.t >= 7.0])) < 0.01
    assert res["v1_ref"][0] == 1.0 and res["v1_ref"][-1] == pytest.approx(2.5)
    assert np.ptp(res["curv"]) > 0.25  # the curvature really varied


def test_waypoint_path_is_tracked():
    """Quintic spline through 6 waypoints (R ~ 2.9 m): after the transient
    |d| < 2 cm (measured <= 5 mm), |theta| < 0.02 rad."""
    res = run("waypoints")
    late = res.t >= 4.0
    assert np.max(np.abs(res["d"][late])) < 0.02
    assert np.max(np.abs(res["theta"][late])) < 0.02
    assert np.max(np.abs(res.v1_error[late])) < 0.02


def test_open_path_ends_the_run():
    sc = load_scenario(SCENARIOS / "waypoints.toml")
    path = PathSpec("waypoints", {"points": [[0.0, 0.0], [5.0, 2.0], [10.0, 0.0]]})
    sc = sc.replace(path=path, controller=dict(R=min(path.path.R, 5.0)),
                    integration=dict(t_final=20.0, dt=1e-4, record_interval=None))
    res = simulate(sc)
    assert res.status is RunStatus.END_OF_PATH and res.ok, res.reason
    assert res["s"][-1] == pytest.approx(path.path.length, abs=0.02)
    assert res.t[-1] < 20.0 and np.isfinite(res["tau1"]).all()
