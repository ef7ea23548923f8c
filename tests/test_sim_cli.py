"""`python -m runtime.sim` / `nhtrack-sim`: outputs, exit codes, messages."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from runtime import sim
from runtime.sim.figures import FIGURES

ROOT = Path(__file__).resolve().parents[1]
PAPER_FILES = ["fig2_d.png", "fig3_theta.png", "fig4_beta.png", "fig4b_v1_error.png",
               "fig5_bhat.png", "fig6_chat.png", "fig7_xy.png"]


def test_paper_writes_figures_summary_and_animation(tmp_path, capsys):
    # 0.3 s on the reference integrator: a smoke test of the outputs, not of convergence.
    code = sim.main(["paper", "--out", str(tmp_path), "--t-final", "0.3",
                     "--no-progress", "--animate", "--csv"])
    assert code == 0
    for name in [*PAPER_FILES, "torques.png", "summary.json", "result.npz", "result.csv",
                 "animation.gif"]:
        assert (tmp_path / name).stat().st_size > 0, name
    assert set(PAPER_FILES) <= set(FIGURES.values())
    for name in PAPER_FILES:
        with Image.open(tmp_path / name) as im:
            assert im.size[0] >= 600 and im.size[1] >= 400
    with Image.open(tmp_path / "animation.gif") as im:
        assert getattr(im, "n_frames", 1) > 2
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["t_final"] == pytest.approx(0.3) and "dt" not in s and s["steps"] > 0
    integ = s["integrator"]
    assert integ["name"] == "cvodes" and integ["rtol"] == 1e-10 and integ["atol"] == 1e-12
    assert integ["steps"] == s["steps"] and integ["rhs_evaluations"] >= integ["steps"]
    assert set(s["final"]) == {"d", "theta", "beta", "v1_error"}
    assert {"min", "max"} <= set(s["bhat"]) and {"min", "max"} <= set(s["chat"])
    assert len(s["tau_max_abs"]) == 2
    timing = s["timing"]  # each wall time named for what it measures, and described
    assert 0 < timing["solve_s"] <= timing["simulate_s"] < timing["command_s"]
    assert set(timing["what"]) == set(timing) - {"what", "steps_per_s"}
    out = capsys.readouterr()
    assert "paper: completed" in out.out


def test_bad_scenario_exit_code_and_message(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[path]\ntype = "spiral"\n[speed]\nv = 3\n[initial]\nq = [0, 1, 0, 0]\n'
                   "[integration]\nt_final = 1\n")
    assert sim.main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "path.type = 'spiral'" in err and "'circle'" in err and "bad.toml" in err
    assert not (tmp_path / "o").exists()


def test_stopped_run_exits_1_and_still_writes(tmp_path, capsys):
    f = tmp_path / "weak.toml"
    f.write_text((ROOT / "scenarios" / "paper_circle.toml").read_text()
                 .replace('preset = "paper"       # k2', 'k2 = 0.01\nk3 = 0.01\nk4 = 0.01\n'
                          'preset = "paper"       # k2')
                 .replace("q = [0.0, 1.0, -0.7328, -0.041]", "q = [0.0, -3.0, -0.5, 0.0]")
                 .replace("v = [0.0, 0.0]", "v = [3.0, 0.0]"))
    code = sim.main(["run", str(f), "--out", str(tmp_path / "o"), "--t-final", "2",
                     "--dt", "1e-4", "--no-progress"])
    assert code == 1
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    # Far from the path (chi ~ 1e6 within 30 ms) CVODES gives up with a Newton failure
    # and says so; fixed-step RK4 at 0.1 ms "leaves the domain" by a diverged step.
    assert s["status"] == "solver_failure" and "CV_" in s["reason"]
    assert "stopped early" in capsys.readouterr().err


def test_coarse_step_is_reported_unresolved(tmp_path, capsys):
    # 0.2 ms, 5x the step the robust term needs: the run completes, unresolved. (At 1 ms
    # whether RK4 completes or leaves the domain at t ~ 0.35 s is decided by rounding:
    # moving d(0) by one to six ulps flips it either way, with any build of the law.)
    assert sim.main(["paper", "--out", str(tmp_path), "--t-final", "3", "--dt", "2e-4",
                     "--solver", "rk4", "--no-progress"]) == 3
    assert "unresolved: dt = 0.0002 s does not resolve the robust term" in capsys.readouterr().err
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "completed" and s["resolved"] is False
    assert 1e-5 < s["stiffness"]["step_limit"] < 1e-4


# `python -m runtime.sim` with SymPy and derive/ unimportable: the simulation is runtime only.
_CHILD = """
import runpy, sys

class Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("sympy", "derive"):
            raise ImportError(f"{name} is blocked in this test")

sys.meta_path.insert(0, Blocker())
sys.argv = ["runtime.sim", *sys.argv[1:]]
try:
    runpy.run_module("runtime.sim", run_name="__main__")
finally:
    bad = sorted(m for m in sys.modules if m.split(".")[0] in ("sympy", "derive"))
    assert not bad, bad
"""


def test_module_entry_point_without_sympy(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), *sys.path]))
    proc = subprocess.run([sys.executable, "-c", _CHILD, "run",
                           str(ROOT / "scenarios" / "straight_line.toml"), "--out",
                           str(tmp_path), "--t-final", "0.2", "--dt", "1e-4", "--no-progress"],
                          capture_output=True, text=True, env=env, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "straight_line: completed" in proc.stdout
    assert (tmp_path / "fig7_xy.png").exists()


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_figure_format_and_dpi(tmp_path, fmt):
    code = sim.main(["paper", "--out", str(tmp_path), "--t-final", "0.2", "--dt", "1e-4",
                     "--no-progress", "--format", fmt, "--dpi", "72"])
    assert code == 0
    for name in FIGURES.values():
        assert (tmp_path / Path(name).with_suffix(f".{fmt}").name).stat().st_size > 0


def test_titles_carry_the_scenario_name(tmp_path):
    import matplotlib.pyplot as plt

    from runtime.sim import figures

    titles = []
    real = plt.Axes.set_title
    plt.Axes.set_title = lambda self, text, *a, **k: (titles.append(text),
                                                      real(self, text, *a, **k))[1]
    try:
        sim.main(["run", str(ROOT / "scenarios" / "sinusoidal.toml"), "--out", str(tmp_path),
                  "--t-final", "0.2", "--no-progress"])
    finally:
        plt.Axes.set_title = real
    main = [t for t in titles if t.startswith("sinusoidal: ")]
    assert len(main) >= 7 and not any("Fig." in t for t in titles), titles
    assert figures.PAPER_NUMBERS["d"] == "Fig. 2"
