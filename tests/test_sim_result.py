"""SimResult: every channel present, summary, save/load round trips (npz and CSV)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from runtime.control import artifacts
from runtime.sim.loop import CHANNELS, simulate
from runtime.sim.result import BASE_CHANNELS, RunStatus, SimResult, _jsonable
from runtime.sim.scenario import Scenario


@pytest.fixture(scope="module")
def short_run() -> SimResult:
    # 0.2 s of the paper scenario in the RK4 loop: enough samples for the I/O checks.
    return simulate(Scenario.paper(t_final=0.2, dt=1e-4).replace(
        integration=dict(solver="rk4")))


def test_every_channel_is_recorded(short_run):
    r = short_run
    diag = artifacts.layout().output("diag").entries
    assert tuple(r.channels) == CHANNELS == BASE_CHANNELS + diag
    assert len(r) == 201 and r.t[0] == 0.0 and r.t[-1] == pytest.approx(0.2)
    for name in CHANNELS:
        assert np.isfinite(r[name]).all(), name
    np.testing.assert_allclose(r.v1_ref, 3.0)
    assert r.v1_error[0] == pytest.approx(-3.0)
    assert r.status is RunStatus.COMPLETED and r.ok and r.reason == ""


def test_summary_has_the_paper_fields(short_run):
    s = short_run.summary()
    for key in ("t_final", "dt", "steps", "final", "bhat", "chat", "tau_max_abs", "timing"):
        assert key in s
    assert s["timing"]["solve_s"] > 0 and s["timing"]["steps_per_s"] > 0
    assert set(s["final"]) == {"d", "theta", "beta", "v1_error"}
    assert s["steps"] == 2000 and s["dt"] == 1e-4
    assert s["bhat"]["interval"] == pytest.approx([1 / 1.4, 1 / 0.8])
    json.dumps(s)  # JSON-able as written to summary.json
    # Peaks over every step are at least the peaks over the recorded samples.
    assert s["tau_max_abs"][0] >= np.max(np.abs(short_run["tau1"]))


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_save_load_round_trip(short_run, tmp_path, suffix):
    file = short_run.save(tmp_path / f"run{suffix}")
    back = SimResult.load(file)
    assert back.status is short_run.status and back.reason == short_run.reason
    assert back.names == short_run.names
    np.testing.assert_array_equal(back.t, short_run.t)  # repr() in CSV is exact
    for name in short_run.channels:
        np.testing.assert_array_equal(back[name], short_run[name])
    # Non-finite numbers (tau_max = inf: no limit) are written as strings.
    assert back.metadata["scenario"] == _jsonable(short_run.metadata["scenario"])
    assert back.summary()["final"] == short_run.summary()["final"]


def test_stopped_run_round_trips(tmp_path):
    r = SimResult(np.array([0.0, 0.1]), {"d": np.array([1.0, 2.0])}, RunStatus.DOMAIN_ERROR,
                  'SteeringError: |beta| < pi/2 fails, "quoted"', {"dt": 0.1})
    for suffix in (".npz", ".csv"):
        back = SimResult.load(r.save(tmp_path / f"stop{suffix}"))
        assert back.status is RunStatus.DOMAIN_ERROR and not back.ok
        assert back.reason == r.reason


def test_bad_inputs():
    with pytest.raises(ValueError, match="shape"):
        SimResult(np.zeros(3), {"d": np.zeros(2)}, RunStatus.COMPLETED)
    r = SimResult(np.zeros(1), {"d": np.zeros(1)}, RunStatus.COMPLETED)
    with pytest.raises(KeyError, match="no such channel"):
        r["nope"]
    with pytest.raises(ValueError, match="npz or .csv"):
        r.save("x.json")
