"""Monte Carlo batches: seeded sampling, deterministic summaries, local == Dask."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from runtime.sim.rollout import CompiledRollout, RolloutCase
from runtime.studies.montecarlo import (
    RunSummary,
    Sampling,
    main,
    run_batch,
    sample_cases,
    summarize,
)

# Short runs keep the module under a few seconds; 0.5 s covers the transient's peak
# torques and enough adaptation to make the runs differ.
BASE = RolloutCase.paper(t_final=0.5)


def _key(s: RunSummary) -> str:
    return json.dumps(s.as_dict(), sort_keys=True)  # NaN == NaN here


def test_sampling_is_seeded_and_within_ranges():
    a = sample_cases(20, seed=3, base=BASE)
    b = sample_cases(20, seed=3, base=BASE)
    c = sample_cases(20, seed=4, base=BASE)
    assert a == b and a != c
    ls = np.array([x.robot.l for x in a])
    rs = np.array([x.robot.r for x in a])
    assert ((0.8 <= ls) & (ls <= 1.4)).all() and ((0.2 <= rs) & (rs <= 0.6)).all()
    assert len({x.robot.m for x in a}) == 20
    # The controller is the base's: it never sees the sampled robot.
    assert all(x.controller == BASE.controller for x in a)


def test_sampling_of_initial_state_and_gains():
    s = Sampling(d0=(-0.5, 0.5), gain_scale=(0.5, 2.0))
    cases = sample_cases(10, seed=0, base=BASE, sampling=s)
    d0 = np.array([c.q0[1] for c in cases])
    assert ((0.5 <= d0) & (d0 <= 1.5)).all() and np.ptp(d0) > 0
    k = np.array([c.controller.k2 for c in cases])
    assert ((0.5 <= k) & (k <= 2.0)).all()
    assert all(c.controller.k2 == c.controller.k3 == c.controller.k4 for c in cases)
    with pytest.raises(ValueError, match="gain_scale"):
        Sampling(gain_scale=(-1.0, 1.0))
    with pytest.raises(ValueError, match="low <= high"):
        Sampling(l=(1.4, 0.8))


def test_summaries_deterministic_and_match_the_trajectories():
    cases = sample_cases(6, seed=1, base=BASE)
    one = run_batch(cases, workers=1, progress=False, trajectories=True)
    two = run_batch(cases, workers=2, progress=False, chunk=1)
    assert [_key(s) for s in one.summaries] == [_key(s) for s in two.summaries]
    assert [s.index for s in two.summaries] == list(range(6))
    for s, res, case in zip(one.summaries, one.trajectories, cases, strict=True):
        assert res.case == case
        assert s.completed and s.steps == 500 and s.t_end == pytest.approx(0.5)
        assert s.final_abs_d == abs(res["d"][-1])
        assert s.peak_abs_tau2 == np.abs(res["tau2"]).max()
        assert s.bhat_min <= s.bhat_max and (s.l, s.r) == (case.robot.l, case.robot.r)


def test_time_to_ball():
    res = CompiledRollout().run(RolloutCase.paper(t_final=5.0))
    s = summarize(0, res, ball=0.5)
    err = np.max(np.abs(np.column_stack([res["d"], res["theta"], res["v1"] - 3.0])), axis=1)
    k = int(round(s.time_to_ball / res.case.dt))
    assert 0 < k < len(err) and (err[k:] <= 0.5).all() and err[k - 1] > 0.5
    assert math.isnan(summarize(0, res, ball=1e-9).time_to_ball)


def test_domain_exit_is_summarized():
    import dataclasses

    bad = dataclasses.replace(BASE, q0=(0.0, 1.0, -0.7328, 1.6))
    batch = run_batch([BASE, bad], workers=2, progress=False)
    ok, ex = batch.summaries
    assert ok.completed and not ex.completed
    assert ex.exit_reason == "beta_within_half_pi" and ex.exit_time == 0.0
    assert batch.aggregate()["exits"] == {"beta_within_half_pi": 1}


def test_dask_cluster_equals_local_run():
    distributed = pytest.importorskip("dask.distributed")
    cases = sample_cases(8, seed=2, base=BASE)
    local = run_batch(cases, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = run_batch(cases, client=client, progress=False, chunk=2)
    assert remote.executor.startswith("dask(tcp://127.0.0.1:")
    assert [_key(s) for s in remote.summaries] == [_key(s) for s in local.summaries]


def test_cli_writes_summaries(tmp_path, capsys):
    assert main(["--runs", "3", "--t-final", "0.2", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    doc = json.loads((tmp_path / "summary.json").read_text())
    assert doc["aggregate"]["runs"] == 3 and doc["settings"]["scheme"] == "zoh"
    rows = (tmp_path / "summaries.csv").read_text().splitlines()
    assert len(rows) == 4 and rows[0].startswith("index,m,I,l,r,completed")
    assert '"runs": 3' in capsys.readouterr().out
