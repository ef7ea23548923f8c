"""A user's mistakes through the command line: one line each, a non-zero exit, no traceback.

Each case is what a new user writes (issue 15): the initial state outside the
domain (in the user's own terms: the d they wrote, R, by how much), a pose far
from the path, ``--out`` naming a file, a quoted number, several bad fields at once,
a step that does not resolve the robust term.  The README's command without
``--out`` works and writes ``out/<scenario name>/``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runtime.sim import simulate
from runtime.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
PAPER = (ROOT / "scenarios" / "paper_circle.toml").read_text()
Q0 = "q = [0.0, 1.0, -0.7328, -0.041]"


def cli(*args, cwd=None):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "runtime.sim", *args], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=600)


def scenario(tmp_path, text, name="mistake"):
    f = tmp_path / f"{name}.toml"
    f.write_text(text)
    return f


# (what, change to the paper's scenario, lines the message must hold, one of them each)
MISTAKES = {
    "d outside the tube": (
        (Q0, "q = [0.0, 6.0, 0.0, 0.0]"),
        ["initial.q[1] (d) = 6: outside the tube |d| < R = 5 m (controller.R) by 1 m",
         "initial.q[1] (d) = 6: 1 - curv d = 1 - 0.2 * 6 = -0.2, must be > 0"]),
    "pose far from the path": (
        (Q0, "pose = [25.0, 0.0, 1.5]\nbeta = 0.0"),
        ["initial.pose = [25, 0, 1.5]: P is 20 m from the path, not closer than R = 5 m"]),
    "pose facing backwards": (
        (Q0, "pose = [4.0, 0.0, -1.5708]\nbeta = 0.0"),
        ["initial.pose = [4, 0, -1.5708]: theta = psi - heading = 3.142 rad, must satisfy "
         "|theta| < pi/2"]),
    "quoted number": (
        ('preset = "paper"       # k2', 'k2 = "1"\npreset = "paper"       # k2'),
        ["controller.k2 = '1': must be a real number"]),
    "every bad controller field": (
        ('preset = "paper"       # k2', 'k2 = "1"\nk3 = -1.0\ntau_max = [5.0, "x"]\n'
         'preset = "paper"       # k2'),
        ["controller.k2 = '1': must be a real number",
         "controller.k3 = -1.0: must be > 0",
         "controller.tau_max[1] = 'x': must be a real number"]),
    "several bad fields": (
        ("t_final = 20.0", "t_final = -1.0\n"), None),
}


@pytest.mark.parametrize("what", MISTAKES)
def test_scenario_mistake_is_one_line_and_exit_2(tmp_path, what):
    (old, new), lines = MISTAKES[what]
    assert old in PAPER
    text = PAPER.replace(old, new)
    if what == "several bad fields":
        text = text.replace("v = 3.0", "v = -3.0")
        lines = ["speed.v = -3.0: must be in (0, inf]",
                 "integration.t_final = -1.0: must be in (0, inf]"]
    f = scenario(tmp_path, text)
    res = cli("run", str(f), "--out", str(tmp_path / "o"), "--no-progress")
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    got = res.stderr.strip().splitlines()
    assert len(got) == len(lines), got
    for want, line in zip(lines, got, strict=True):
        assert line.startswith(f"nhtrack-sim: {f}: {want}"), (want, line)
    assert not (tmp_path / "o").exists()


def test_out_naming_a_file_is_refused(tmp_path):
    (tmp_path / "afile").write_text("x")
    res = cli("paper", "--out", str(tmp_path / "afile"), "--t-final", "0.01")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip() == (f"nhtrack-sim: --out {tmp_path / 'afile'}: is a file, not a "
                                  "folder; give a folder (it is created if missing)")


def test_readme_command_without_out_writes_out_scenario_name(tmp_path):
    # The README's `python -m runtime.sim run scenarios/sinusoidal.toml`, shortened.
    res = cli("run", str(ROOT / "scenarios" / "sinusoidal.toml"), "--t-final", "0.3",
              "--no-progress", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    s = json.loads((tmp_path / "out" / "sinusoidal" / "summary.json").read_text())
    assert s["status"] == "completed" and s["samples"] == 301
    # 0.3 s is inside the initial transient: the step is not judged on it.
    assert s["resolved"] is None and "transient" in s["stiffness"]["why"]


def test_run_that_stops_at_once_has_a_summary_and_the_path_figure(tmp_path):
    # Noise of 100 m on the measured d: the law refuses the very first measurement.
    f = scenario(tmp_path, PAPER + "\n[noise]\nsigma = [0.0, 100.0, 0.0, 0.0, 0.0, 0.0]\n")
    res = cli("run", str(f), "--out", str(tmp_path / "o"), "--no-progress")
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith(
        "nhtrack-sim: the run stopped early: OutsideTubeError")
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "domain_error" and s["samples"] == 0
    assert "fig7_xy.png" in s["files"]


def test_zero_sample_summary_from_the_api(tmp_path):
    f = scenario(tmp_path, PAPER + "\n[noise]\nsigma = [0.0, 100.0, 0.0, 0.0, 0.0, 0.0]\n")
    res = simulate(load_scenario(f))
    s = res.summary()
    assert s["status"] == "domain_error" and s["samples"] == 0 and s["reason"]
    assert np.isnan(res.extremum("d")[0])
    json.dumps(s)


def test_unresolved_step_exit_3(tmp_path):
    # The RK4 loop at a given 0.2 ms step (CVODES, the default here, chooses its own): 5x
    # what the robust term needs, completes unresolved (at 1 ms completing or leaving the
    # domain is a matter of rounding, see test_sim_cli.test_coarse_step_is_reported_unresolved).
    f = scenario(tmp_path, PAPER.replace("dt = 2e-5", "dt = 2e-4\nsolver = \"rk4\"").replace(
        "t_final = 20.0", "t_final = 3.0"))
    res = cli("run", str(f), "--out", str(tmp_path / "o"), "--no-progress")
    assert res.returncode == 3, res.stderr
    assert res.stderr.strip().startswith("nhtrack-sim: unresolved: dt = 0.0002 s")
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["resolved"] is False
