"""The physics study (runtime.studies.physics): the controllers see only their knowledge,
the compiled law closes the loop on the MuJoCo car, agrees with the project's plant on
Section V's transient, every row has the report's fields, and docs/physics.md is the
rendering of the committed results.

The MuJoCo tests skip without the optional extra (``pip install 'nhtrack[mujoco]'``).
"""

from __future__ import annotations

import ast
import json
import math
from pathlib import Path

import numpy as np
import pytest

from runtime.sim.scenario import Scenario
from runtime.studies import physics
from runtime.studies.compare import registry
from runtime.studies.compare.cases import Case
from runtime.studies.compare.knowledge import Knowledge
from runtime.studies.compare.loop import run_case
from runtime.studies.compare.tracker import Tracker
from runtime.studies.physics import agreement, controllers, metrics, report, runner
from runtime.studies.physics.scenarios import Run

ROOT = Path(__file__).resolve().parents[1]
PKG = Path(physics.__file__).parent
#: The fields every row of physics.json carries (issue 23).
ROW_KEYS = ("engine", "controller", "scenario", "mu", "v1_ref", "beta_limit", "noise",
            "completed", "reason", "d_rms_late", "d_max_late", "slip_max", "peak_tau",
            "late_peak_tau", "limited_fraction", "beta_max", "realtime_factor")

try:
    import mujoco  # noqa: F401
    _HAVE_MUJOCO = True
except ImportError:
    _HAVE_MUJOCO = False
needs_mujoco = pytest.mark.skipif(
    not _HAVE_MUJOCO, reason="the MuJoCo car needs the optional extra: "
                             "pip install 'nhtrack[mujoco]'")


def test_the_controllers_module_never_sees_the_true_robot():
    tree = ast.parse((PKG / "controllers.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.module not in ("runtime.sim.plant", "runtime.sim.mujoco_car")
            assert not {"RobotParams", "MujocoCar"} & {a.name for a in node.names}
        if isinstance(node, ast.Name):
            assert node.id not in ("RobotParams", "Plant", "MujocoCar"), node.id


@pytest.mark.parametrize("name", [n for n in controllers.CONTROLLERS
                                  if n not in controllers.SLOW])
def test_every_entry_builds_a_tracker_from_knowledge(name):
    sc = Scenario.paper()
    know = Knowledge(params=sc.controller, path=sc.path.path, speed=sc.speed, Ts=1e-3,
                     tau_max=(2.0, 2.0))
    tracker = controllers.make(name, know)
    assert isinstance(tracker, Tracker) and tracker.name == name
    with pytest.raises(ValueError, match="controller='nope'"):
        controllers.make("nope", know)


def test_the_law_entry_is_the_compiled_law_with_the_actuator_limit():
    sc = Scenario.paper()
    know = Knowledge(params=sc.controller, path=sc.path.path, speed=sc.speed, Ts=1e-3,
                     tau_max=(2.0, math.inf))
    law = controllers.make(controllers.LAW, know)
    assert law.params.tau_max == (2.0, None) and law.params.kappa_ts == 2.0
    assert law.controller.backend.value == "compiled"
    assert law.est0 == [sc.controller.b0, sc.controller.c0, 0.0, 0.0][:law.n_est]
    # The offset-free law carries (bhat, chat, what1, what2) from its documented start.
    of = controllers.make("offset_free_printed", know)
    assert of.n_est == 4 and of.variant.value == "offset_free"
    assert of.est0 == list(of.params.initial_estimates())


def test_the_rows_are_the_comparisons_with_its_committed_picks():
    rows = registry.entries()
    picks = registry.committed_picks()
    for name, entry in controllers.CONTROLLERS.items():
        assert name in rows and entry.family == rows[name].family
        assert entry.tuned == (name in picks)
        if entry.tuned:
            assert entry.setting == picks[name]
    sc = Scenario.paper()
    know = Knowledge(params=sc.controller, path=sc.path.path, speed=sc.speed, Ts=1e-3,
                     tau_max=(2.0, 2.0))
    tuned = controllers.make("sampled_tuned", know)
    assert tuned.params.gamma1 == picks["sampled_tuned"]["gamma1"] != sc.controller.gamma1
    with pytest.raises(ValueError, match="not rows of the comparison's registry"):
        controllers.registry_entries(("sampled_printed", "nope_tuned"))


def test_the_plant_runs_are_the_comparisons_loop_with_the_same_tracker():
    run = Run("plant", controllers.LAW, "circle", 3.0, noise=False)
    row, data = runner.execute(run, t_final=1.0, t_late=0.5, keep=("d",))
    ref = run_case(Case("circle", Scenario.paper(), t_final=1.0, tau_max=(2.0, 2.0)),
                   lambda k: controllers.make(controllers.LAW, k))
    assert np.array_equal(data["d"], ref.data["d"])
    assert set(ROW_KEYS) <= set(row) and row["slip_max"] == 0.0 and row["mu"] is None


def test_a_loss_is_explained_by_friction_first_then_by_the_plant():
    base = {"completed": True, "d_max_late": 1.0, "mu": 0.15, "friction_needed": 0.18,
            "slip_at_loss": 0.5, "stop_at_loss": 0.9, "chi_at_loss": 1e9}
    assert not metrics.tracking(base)
    assert metrics.cause(base) == "friction"
    ok = dict(base, mu=0.6)
    assert metrics.cause(ok, plant={"completed": False, "d_max_late": None}) == "plant"
    assert metrics.cause(ok) == "slip"
    assert metrics.cause(dict(ok, slip_at_loss=0.01)) == "steering_stop"
    assert metrics.cause(dict(ok, slip_at_loss=0.01, stop_at_loss=0.0)) == "chi"
    assert metrics.cause(dict(ok, slip_at_loss=0.01, stop_at_loss=0.0, chi_at_loss=50)) == "other"
    assert metrics.friction_needed(3.0, 0.2) == pytest.approx(9 * 0.2 / 9.81)


@needs_mujoco
def test_the_compiled_law_closes_the_loop_on_the_mujoco_car():
    run = Run("mujoco", controllers.LAW, "circle", 3.0, noise=False, mu=1.0, beta_limit=0.6)
    row, data = runner.execute(run, t_final=4.0, t_late=3.0, keep=("t", "d", "tau1"))
    assert row["completed"], row["reason"]
    assert set(ROW_KEYS) <= set(row)
    # From d = 1 m the law settles within ~3 s on the 2 N m actuator (measured: 0.2 mm at
    # 3 s, 6 mm at the end of a 20 s run, the contact's creep); 2 cm leaves room.
    assert row["d_max_late"] < 0.02
    # The launch saturates the drive (2 N m, about the traction limit at mu = 1).
    assert row["peak_tau"][0] == pytest.approx(2.0) and row["limited_fraction"] > 0
    assert row["slip_max"] < 0.1 and row["beta_max"] <= 0.61
    assert row["realtime_factor"] > 0 and row["tracking"] and row["t_lost"] is None


@needs_mujoco
def test_the_offset_free_law_closes_the_loop_on_the_mujoco_car():
    run = Run("mujoco", "offset_free_printed", "circle", 3.0, noise=False, mu=1.0,
              beta_limit=0.6)
    row, data = runner.execute(run, t_final=4.0, t_late=3.0)
    assert row["completed"], row["reason"]
    # Its four estimates advance through the compiled kernel (measured: late max |d|
    # 4.6 mm at 3-4 s on the 2 N m actuator, the sampled law's 8.1 mm); 2 cm leaves room.
    assert row["d_max_late"] < 0.02 and row["tracking"]
    assert row["chi_max"] > 0 and row["beta_max"] <= 0.61


@needs_mujoco
def test_mujoco_and_the_plant_agree_through_section_vs_transient():
    t_final = 1.5
    mj = agreement._mujoco(agreement.agreement_car(), t_final)
    pl = agreement._plant(agreement.PLANT_SUBSTEPS, t_final)
    assert mj.completed and pl.completed
    c = agreement.compare_runs(mj.data, pl.data, t_transient=1.0)
    # The same law on both, from the same state: the torque mapping (tau1 / r along the
    # wheel, tau2 on the hinge) and the inertias are right when the transient's 1 m of d
    # and its 43 N m launch agree to the contact's creep (measured: 6 mm, 0.1 N m).
    assert c["d_max_diff_transient"] < 0.01
    assert c["peak_tau_mujoco"] == pytest.approx(c["peak_tau_plant"], rel=0.01)
    assert c["beta_max_diff_transient"] < 0.02


def test_docs_physics_md_is_the_rendering_of_the_committed_results():
    results = json.loads((ROOT / "results" / "physics.json").read_text())
    text = (ROOT / "docs" / "physics.md").read_text()
    block = text.split(report.DOCS_BEGIN, 1)[1].split(report.DOCS_END, 1)[0]
    assert block.strip() == report.markdown(results).strip(), (
        "docs/physics.md is stale: run make physics (or make docs after "
        "python -m docsgen refresh physics)")
