"""The comparison of issue 14 (runtime.studies.compare): the controllers never see the true
robot, each tracks the nominal circle, the MPC's solve succeeds, the loop agrees with
runtime.sim.loop, and ``python -m runtime.studies.compare --quick`` writes its outputs."""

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
from runtime.sim.plant import RobotParams
from runtime.sim.scenario import Mode, Scenario
from runtime.studies import compare
from runtime.studies.compare import nmpc
from runtime.studies.compare.cases import Case
from runtime.studies.compare.loop import knowledge, run_case
from runtime.studies.compare.paper_law import PaperLaw
from runtime.studies.compare.runner import CONTROLLERS, main

PKG = Path(compare.__file__).parent
#: The controller side of the separation: none of these may know the true robot.
CONTROLLER_MODULES = ("knowledge", "tracker", "lowlevel", "pathframe", "pure_pursuit",
                      "stanley", "nmpc", "paper_law")
#: The nominal robot: the midpoints of the known intervals (what the peers model).
NOMINAL = RobotParams(l=1.1, r=0.4, m=1.25, I=1.25, I_s=0.0625)
REQUIRED_KEYS = ("controller", "scenario", "completed", "d_rms_late", "d_max_late",
                 "theta_max_late", "peak_tau", "tau2_tv_late", "step_us_median", "step_us_p99")


@pytest.mark.parametrize("module", CONTROLLER_MODULES)
def test_controllers_never_see_the_true_robot(module):
    tree = ast.parse((PKG / f"{module}.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.module != "runtime.sim.plant", f"{module} imports the plant"
            assert "RobotParams" not in {a.name for a in node.names}, module
        if isinstance(node, ast.Name):
            assert node.id not in ("RobotParams", "Plant"), f"{module} uses {node.id}"
    fields = {f.name for f in dataclasses.fields(compare.knowledge.Knowledge)}
    assert fields == {"params", "path", "speed", "Ts", "tau_max"}


@pytest.fixture(scope="module")
def nominal_circle():
    """Section V's circle and initial state with the nominal robot, 12 s."""
    return Case("nominal_circle", Scenario.paper().replace(robot=NOMINAL), t_final=12.0,
                t_late=8.0)


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_each_controller_tracks_the_nominal_circle(nominal_circle, name):
    run = run_case(nominal_circle, CONTROLLERS[name][0])
    assert run.status == "completed", run.reason
    D = run.data
    late = D["t"] >= nominal_circle.t_late
    d_late = np.abs(D["d"][late]).max()
    v_late = np.abs(D["v1"][late] - D["v_ref"][late]).max()
    R, l = 5.0, NOMINAL.l
    if name in ("pure_pursuit", "nmpc"):
        # With the exact wheelbase, pure pursuit's circle through the look-ahead point
        # and the MPC's model both have P on the path at steady state (zero geometric
        # offset; measured ~1e-7 m): 1 mm leaves room for the actuator loops.
        assert d_late < 1e-3 and v_late < 1e-3, (d_late, v_late)
    elif name == "stanley":
        # Stanley puts the front axle F on the path; P then runs on the concentric
        # circle of radius sqrt(R^2 - l^2): d = R - sqrt(R^2 - l^2) = 0.1226 m.
        f_late = np.abs(run.stats["front_axle_d"][late]).max()
        assert f_late < 1e-3, f_late
        assert abs(d_late - (R - math.sqrt(R * R - l * l))) < 1e-3, d_late
        assert v_late < 1e-3, v_late
    else:
        # The paper's law: a tenth of the robustness ball (5 cm); b0 = 1/1.1 = b here,
        # measured 0.2 mm (sampled variant) and 1.5 mm (printed law, chattering).
        assert d_late < 5e-3, d_late


def test_the_mpc_solve_succeeds():
    case = Case("circle", Scenario.paper(), t_final=0.2)
    know = knowledge(case)
    ctrl = nmpc.NMPC(know)
    m = compare.knowledge.Measurement()
    m.s, m.d, m.theta, m.beta = 0.0, 1.0, -0.7328, -0.041  # Section V's initial state
    m.v_ref, m.curv = 3.0, (0.2, 0.0, 0.0, 0.0)
    ctrl.reset(m)
    ctrl.step(m)
    st = ctrl.nlp["solver"].stats()
    assert st["return_status"] in nmpc._OK, st["return_status"]
    assert st["iter_count"] < nmpc.IPOPT_OPTIONS["max_iter"]
    assert not ctrl.failures
    beta_cmd, v_cmd = ctrl._u
    tol = 1e-6  # IPOPT relaxes bounds by ~1e-8 relative (bound_relax_factor)
    assert abs(beta_cmd) <= compare.knowledge.BETA_MAX + tol and -tol <= v_cmd <= 3.75 + tol
    cold = ctrl.iters[0]
    for k in range(1, 51):  # one more update (50 calls at 1 kHz = one MPC interval)
        m.t = k * 1e-3
        ctrl.step(m)
    assert len(ctrl.iters) == 2 and not ctrl.failures
    assert ctrl.iters[1] <= cold, ctrl.iters  # the warm start does not cost more


def test_the_loop_reproduces_runtime_sim(tmp_path):
    """The paper's law in the comparison loop is runtime.sim.loop's sampled mode, exactly."""
    params = ControllerParams.paper().with_variant(LawVariant.SAMPLED)
    sc = Scenario.paper().replace(controller=params, integration=dict(
        mode=Mode.SAMPLED, Ts=1e-3, dt=2.5e-4, t_final=2.0, record_interval=1e-3))
    ref = simulate(sc)
    run = run_case(Case("circle", sc, t_final=2.0), lambda k: PaperLaw(k, LawVariant.SAMPLED))
    assert ref.status.value == "completed" and run.status == "completed"
    n = len(ref.t)
    assert np.array_equal(run.data["t"][:n], ref.t)
    assert np.abs(run.data["d"][:n] - ref["d"]).max() < 1e-12
    assert np.abs(run.data["tau2"][:n] - ref["tau2"]).max() < 1e-9


def test_quick_compare_writes_the_table_and_figures(tmp_path):
    assert main(["--out", str(tmp_path), "--quick", "--processes", "1"]) == 0
    rep = json.loads((tmp_path / "compare.json").read_text())
    assert {r["controller"] for r in rep["rows"]} == set(CONTROLLERS)
    for r in rep["rows"]:
        missing = [k for k in REQUIRED_KEYS if k not in r]
        assert not missing, missing
        assert len(r["peak_tau"]) == 2
        assert r["completed"], (r["controller"], r["reason"])
    assert (tmp_path / "compare.md").read_text().startswith("### Results")
    for name in rep["figures"]:
        assert (tmp_path / name).stat().st_size > 10_000
