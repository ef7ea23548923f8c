"""The comparison (runtime.studies.compare, docs/comparison.md): the controllers never see the
true robot; each peer does what it is built for on short runs (the LQR holds P on the circle
with the exact wheelbase and removes the offset of a wrong one, the wheelbase estimate
converges inside its bounds, the NMPC's set points apply one solve late, Stanley regulates
P); the loop's compiled plant step is the RK4 of runtime.sim.loop; the tuning's search finds
a known optimum within its budget and the table uses the committed picks; the docs' block
is the rendering of the committed results; ``--quick`` writes every output key."""

from __future__ import annotations

import ast
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from runtime.control import ControllerParams, LawVariant
from runtime.sim.loop import simulate
from runtime.sim.plant import Plant, RobotParams
from runtime.sim.scenario import Mode, Scenario
from runtime.studies import compare
from runtime.studies.compare import cases as cases_mod
from runtime.studies.compare import lqr, nmpc, registry, runner, tuning, verdict
from runtime.studies.compare.cases import Case
from runtime.studies.compare.loop import knowledge, run_case
from runtime.studies.compare.paper_law import DerivedLaw
from runtime.studies.compare.plantstep import step_kernel
from runtime.studies.compare.pure_pursuit import PurePursuit
from runtime.studies.compare.runner import main
from runtime.studies.compare.stanley import Stanley

PKG = Path(compare.__file__).parent
ROOT = Path(__file__).resolve().parents[1]
#: The controller side of the separation: none of these may know the true robot.
CONTROLLER_MODULES = ("knowledge", "tracker", "lowlevel", "pathframe", "pure_pursuit",
                      "stanley", "nmpc", "paper_law", "lqr", "estimators", "integral",
                      "registry")
#: The nominal robot: the midpoints of the known intervals (what the peers model).
NOMINAL = RobotParams(l=1.1, r=0.4, m=1.25, I=1.25, I_s=0.0625)
ROW_KEYS = ("controller", "scenario", "completed", "d_rms_late", "d_max_late",
            "theta_max_late", "peak_tau", "tau2_tv_late", "step_us_median", "step_us_p99",
            "family", "features", "tuned", "variant", "cpu_us_median")
FAR_KEYS = ("controller", "family", "runs", "in_ball", "limit_respected")


@pytest.mark.parametrize("module", CONTROLLER_MODULES)
def test_controllers_never_see_the_true_robot(module):
    tree = ast.parse((PKG / f"{module}.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.module not in ("runtime.sim.plant", "runtime.studies.compare.loop",
                                       "runtime.studies.compare.cases"), module
            assert "RobotParams" not in {a.name for a in node.names}, module
        if isinstance(node, ast.Name):
            assert node.id not in ("RobotParams", "Plant"), f"{module} uses {node.id}"
    fields = {f.name for f in dataclasses.fields(compare.knowledge.Knowledge)}
    assert fields == {"params", "path", "speed", "Ts", "tau_max"}


def test_every_entry_is_built_from_knowledge_alone():
    know = knowledge(Case("c", Scenario.paper(), t_final=0.1))
    for name, e in registry.entries().items():
        tracker = e.make(know)
        assert set(e.features) <= set(registry.FEATURES), name
        assert e.family in ("derived", "peer") and (e.variant is None) == (e.family == "peer")
        assert tracker.know is know


@pytest.fixture(scope="module")
def nominal_circle():
    """Section V's circle and initial state with the nominal robot, 12 s."""
    return Case("nominal_circle", Scenario.paper().replace(robot=NOMINAL), t_final=12.0,
                t_late=8.0)


def _late(case, run):
    D = run.data
    late = D["t"] >= case.t_late
    return np.abs(D["d"][late]).max(), np.abs(D["v1"][late] - D["v_ref"][late]).max()


@pytest.mark.parametrize("name", [n for n in registry.entries() if not n.startswith("nmpc")])
def test_each_controller_tracks_the_nominal_circle(nominal_circle, name):
    run = run_case(nominal_circle, registry.entries()[name].make, name=name)
    assert run.status == "completed", run.reason
    d_late, v_late = _late(nominal_circle, run)
    # A tenth of the robustness ball (5 cm) from 8 s on: the derived laws measured 0.2 mm
    # (sampled) and 1.5 mm (printed, chattering) with b0 = 1/1.1 = b; a peer's model is
    # exact here, what is left is its integral's slow return from the transient.
    assert d_late < 5e-3 and v_late < 5e-2, (d_late, v_late)


def test_the_lqr_holds_p_with_the_exact_wheelbase_and_integrates_a_wrong_one(nominal_circle):
    # Without integral action and with the exact l, the feed-forward atan(l curv) is the
    # steady steering: d -> 0 (the lag model and the gain schedule are exact at steady state).
    run = run_case(nominal_circle, lambda k: lqr.PathLQR(k, integral=False))
    assert run.status == "completed"
    d_late, v_late = _late(nominal_circle, run)
    assert d_late < 1e-5 and v_late < 1e-3, (d_late, v_late)
    # The paper's robot (l = 1.3 against the model's 1.1): without the integral an offset
    # stays; with it d goes to zero (measured 4.6e-2 m against < 1 mm at 12 s).
    circle = Case("circle", Scenario.paper(), t_final=12.0, t_late=8.0)
    off = _late(circle, run_case(circle, lambda k: lqr.PathLQR(k, integral=False)))[0]
    on = run_case(circle, lambda k: lqr.PathLQR(k))
    assert off > 0.01 and _late(circle, on)[0] < 0.1 * off, (off, _late(circle, on)[0])
    gains = np.array(lqr.lqr_gain(3.0, 1.1, 1e-3, nmpc.actuator_lags()[0], (16.0, 4.0, 4.0)))
    assert np.all(gains > 0), gains  # every error pushes the set point the right way


def test_the_wheelbase_estimate_converges_inside_its_bounds():
    case = Case("circle", Scenario.paper(), t_final=12.0, t_late=8.0)  # l = 1.3
    run = run_case(case, lambda k: lqr.PathLQR(k, adaptive=True))
    assert run.status == "completed"
    b = run.stats["bhat"]
    p = case.scenario.controller
    assert np.all(b >= 1 / p.l_max) and np.all(b <= 1 / p.l_min)
    # 1/1.3 = 0.769 from the start 1/1.1 = 0.909; the filtered regression is exact on the
    # circle at steady state (measured 0.7693 at 20 s): 1 % after 12 s.
    assert abs(b[-1] - 1 / 1.3) < 0.01 / 1.3, b[-1]


def test_the_load_shift_changes_the_plant_and_the_estimate_follows():
    shift = next(c for c in cases_mod.cases() if c.name == "circle_load_shift")
    case = dataclasses.replace(shift, t_final=26.0, t_late=22.0)
    run = run_case(case, lambda k: lqr.PathLQR(k, adaptive=True))
    b, t = run.stats["bhat"], run.data["t"]
    before = b[np.searchsorted(t, cases_mod.SHIFT_TIME) - 1]
    assert abs(before - 1 / 1.3) < 0.01 and abs(b[-1] - 1 / 1.17) < 0.01, (before, b[-1])


def test_the_nmpc_applies_each_solution_one_solve_late():
    case = Case("circle", Scenario.paper(), t_final=0.3)
    every = round(nmpc.DT / case.Ts)
    for delay in (True, False):
        made = {}
        run = run_case(case, lambda k, d=delay, m=made: m.setdefault("c", nmpc.NMPC(k, delay=d)))
        ctrl = made["c"]
        assert run.status == "completed" and not ctrl.failures
        lag = nmpc.DT if delay else 0.0
        assert len(ctrl.applied_at) >= 4
        assert all(math.isclose(ta - ts, lag, abs_tol=1e-12) for ts, ta in ctrl.applied_at)
        bs = run.data["beta_set"]
        changes = np.flatnonzero(np.diff(bs) != 0) + 1
        assert np.all(changes % every == 0), changes  # set points move only at updates
        if delay:  # until the first solution arrives the measured steering angle is held
            assert np.all(bs[:every] == case.scenario.initial.q[3])


def test_pure_pursuit_holds_p_with_the_exact_wheelbase(nominal_circle):
    # On a circle the look-ahead arc is the path itself: with the exact l, P on the path
    # (measured ~1e-8 m), with or without the feed-forward (they agree on a circle).
    for ff in (True, False):
        run = run_case(nominal_circle, lambda k, f=ff: PurePursuit(k, k_i=0.0, feedforward=f))
        assert _late(nominal_circle, run)[0] < 1e-5


def test_stanley_is_scored_at_the_point_it_regulates(nominal_circle):
    # On the image curve Q + l T, e = 0 and theta_e = 0 is exactly d = 0, theta = 0.
    run = run_case(nominal_circle, lambda k: Stanley(k, k_i=0.0))
    late = run.data["t"] >= nominal_circle.t_late
    assert np.abs(run.stats["front_axle_e"][late]).max() < 1e-4
    assert np.abs(run.data["d"][late]).max() < 1e-4


def test_the_compiled_plant_step_is_the_python_rk4():
    k = step_kernel(4)
    robot = RobotParams.paper()
    x, tau = np.array([0.3, 1.2, 0.4, 0.2, 2.0, 0.5]), np.array([3.0, -1.5])
    k["theta_plant"][:] = robot.as_vector()
    k["x"][:], k["tau"][:], k["h"][0], k["lag"][0], k["a2"][0] = x, tau, 2.5e-4, 0.0, 0.0
    k.run()
    plant = Plant(robot)
    X, h = x.copy(), 2.5e-4
    for _ in range(4):
        a = plant.world(X, tau)
        b = plant.world(X + h / 2 * a, tau)
        c = plant.world(X + h / 2 * b, tau)
        e = plant.world(X + h * c, tau)
        X = X + h / 6 * (a + 2 * (b + c) + e)
    assert np.array_equal(k["x_next"], X)
    # the steering actuator: a2' = (tau2 - a2) / T from a2 = 0, over one period
    k["lag"][0], k["a2"][0] = 1 / 0.02, 0.0
    k.run()
    assert math.isclose(k["a2_next"][0], -1.5 * (1 - math.exp(-1e-3 / 0.02)), rel_tol=1e-9)


def test_the_loop_reproduces_runtime_sim():
    """The sampled law in the comparison loop is runtime.sim.loop's sampled mode."""
    params = ControllerParams.paper().with_variant(LawVariant.SAMPLED)
    sc = Scenario.paper().replace(controller=params, integration=dict(
        mode=Mode.SAMPLED, Ts=1e-3, dt=2.5e-4, t_final=2.0, record_interval=1e-3))
    ref = simulate(sc)
    run = run_case(Case("circle", sc, t_final=2.0), lambda k: DerivedLaw(k, LawVariant.SAMPLED))
    assert ref.status.value == "completed" and run.status == "completed"
    n = len(ref.t)
    assert np.array_equal(run.data["t"][:n], ref.t)
    assert np.abs(run.data["d"][:n] - ref["d"]).max() < 1e-12
    assert np.abs(run.data["tau2"][:n] - ref["tau2"]).max() < 1e-9


def test_the_compass_search_finds_a_known_optimum_within_its_budget():
    params = (registry.Param("a", 1.0, 0.01, 100.0), registry.Param("b", 1.0, 0.5, 100.0))

    def evaluate(settings):  # minimum at a = 7 inside, b = 0.3 outside: b clips at 0.5
        return [{"cost": math.log(s["a"] / 7) ** 2 + math.log(s["b"] / 0.3) ** 2}
                for s in settings]

    best, done, _ = tuning.compass_search(params, {"a": 1.0, "b": 1.0}, evaluate, budget=30)
    assert len(done) <= 30
    assert abs(math.log(best["setting"]["a"] / 7)) < 0.1 and best["setting"]["b"] == 0.5
    assert all(0.01 <= d["setting"]["a"] <= 100 and d["setting"]["b"] >= 0.5
               for d in done.values())


def test_every_case_starts_inside_its_path():
    # On an open path of finite length the ends bound the domain: a start at s = 0 leaves
    # it as soon as a controller's first torque backs the robot up by a hair.
    for case in cases_mod.cases():
        path, s0 = case.scenario.path.path, case.scenario.initial.q[0]
        if not path.closed and math.isfinite(path.length):
            assert 0.5 <= s0 <= path.length - 0.5, (case.name, s0)


def test_the_offset_free_law_is_tuned_like_the_others():
    # Its searched gains start at the variant's printed values, inside their intervals
    # (a Param outside raises), and the search had the same budget as every controller's.
    t = registry.tunables()["offset_free_tuned"]
    printed = ControllerParams.paper().with_variant(LawVariant.OFFSET_FREE)
    assert t.start["gamma_w1"] == printed.gamma_w[0] and t.start["k"] == printed.k2
    picks = json.loads(registry.TUNING_JSON.read_text())["controllers"]
    assert picks["offset_free_tuned"]["evaluated"] <= tuning.BUDGET
    assert {r["budget"] for r in picks.values()} == {tuning.BUDGET}
    law = registry.entries()["offset_free_tuned"].make(
        knowledge(Case("c", Scenario.paper(), t_final=0.1)))
    assert law.params.delta1 == 0.0 and len(law.est0) == 4


def test_the_table_uses_the_committed_picks():
    picks = registry.committed_picks()
    entries = registry.entries()
    for name, t in registry.tunables().items():
        if name in picks:
            assert entries[name].tuned and entries[name].setting == picks[name]
            assert set(picks[name]) == {p.name for p in t.params}
        elif name in entries:
            assert not entries[name].tuned


def test_the_committed_results_hold_every_controller_and_its_far_starts():
    """results/compare.json (what make docs renders docs/comparison.md and the README from;
    tests/test_docs.py checks the pages against it) is a full run of today's registry."""
    ref = json.loads((ROOT / "results" / "compare.json").read_text())
    names = {r["controller"] for r in ref["rows"]}
    assert names == set(ref["controllers"]) == set(registry.entries())
    assert {f["controller"] for f in ref["far_starts"]} == names
    assert all(f["runs"] >= 200 for f in ref["far_starts"])
    for r in ref["rows"]:
        missing = [k for k in ROW_KEYS if k not in r]
        assert not missing, (r["controller"], r["scenario"], missing)
    assert {n: r["pick"] for n, r in ref["tuning"].items()} == registry.committed_picks()


def test_far_starts_are_taken_over_only_for_unchanged_controllers_and_cases():
    far = {"runs_per_path": 100, "seed": 20}
    d = {"description": "x", "setting": {"a": 1.0}, "variant": None, "tuned": True}
    prev = {"settings": {"far": far},
            "controllers": {"same": d, "moved": dict(d, setting={"a": 2.0})},
            "far_start_runs": [{"controller": "same", "case": "f0"},
                               {"controller": "moved", "case": "f0"}]}
    now = {"same": d, "moved": d, "new": d}
    assert list(runner.reusable_far(prev, far, now)) == ["same"]
    assert runner.reusable_far(prev, dict(far, seed=21), now) == {}
    # A derived law whose generated law changed (another derive/ source hash) is re-run.
    law = dict(d, law_source="aaaa")
    prev["controllers"]["law"] = law
    prev["far_start_runs"].append({"controller": "law", "case": "f0"})
    assert "law" in runner.reusable_far(prev, far, {"law": law})
    assert runner.reusable_far(prev, far, {"law": dict(law, law_source="bbbb")}) == {}


def test_the_verdict_reads_the_rows():
    def r(c, s, d, fam, tuned, tv=1.0, feats=()):
        return {"controller": c, "scenario": s, "d_rms_late": d, "d_max_late": d,
                "family": fam, "tuned": tuned, "completed": True, "status": "completed",
                "tau2_tv_late": tv, "features": list(feats)}
    rows = []
    for s in ("circle_noise", "sinusoidal_noise", "waypoints"):
        rows += [r("a_tuned", s, 1e-3, "derived", True, tv=5.0),
                 r("b_tuned", s, 2e-3, "derived", True),
                 r("p", s, 1.5e-3, "peer", True, tv=2.0, feats=("integral",))]
    far = [{"controller": "a_tuned", "family": "derived", "runs": 4, "in_ball": 3},
           {"controller": "p", "family": "peer", "runs": 4, "in_ball": 4}]
    t = verdict.targets({"rows": rows, "far_starts": far})
    assert t["best_derived"] == "a_tuned" and t["tracking"]["met"]
    assert not t["smoothness"]["met"] and not t["far_starts"]["met"]
    assert t["tuned_peer_with_integral"]["met"] and not t["tuned_peer_with_adaptive_wheelbase"][
        "met"]


def test_quick_compare_writes_the_table_and_figures(tmp_path):
    assert main(["--out", str(tmp_path), "--quick", "--processes", "1"]) == 0
    rep = json.loads((tmp_path / "compare.json").read_text())
    names = set(registry.entries())
    assert {r["controller"] for r in rep["rows"]} == names
    for r in rep["rows"]:
        missing = [k for k in ROW_KEYS if k not in r]
        assert not missing, missing
        assert r["completed"], (r["controller"], r["reason"])
        assert r["cpu_us_median"] > 0 and r["implementation"]
    assert {f["controller"] for f in rep["far_starts"]} == names
    for f in rep["far_starts"]:
        assert all(k in f for k in FAR_KEYS) and f["runs"] == 4
        assert 0 <= f["limit_respected"] <= f["in_ball"] <= f["runs"]
    assert (tmp_path / "compare.md").read_text().startswith("### Every run")
    for name in rep["figures"]:
        assert (tmp_path / name).stat().st_size > 10_000
