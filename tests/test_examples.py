"""Every script in examples/ runs (shortened through NHTRACK_EXAMPLE_T) and says what it did."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {
    "own_gains.py": (["paper gains", "k = 2, Kp = 4 I"], "1.5"),
    "follow_track.py": (["track: 2400 points", "after the transient", "track_xy.png"], "3"),
    "sampled_data.py": (["law 'sampled'", "law 'paper'"], "1"),
    "plot_results.py": (["sinusoidal: completed", "figures as SVG"], "1"),
    "monte_carlo.py": (["runs of", "settled"], "1"),
}


def test_every_example_is_listed():
    assert {p.name for p in (ROOT / "examples").glob("*.py")} == set(EXAMPLES)


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_runs(tmp_path, name):
    expect, t = EXAMPLES[name]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NHTRACK_EXAMPLE_T": t,
           "NHTRACK_EXAMPLE_RUNS": "4"}
    res = subprocess.run([sys.executable, str(ROOT / "examples" / name)], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    for text in expect:
        assert text in res.stdout, (text, res.stdout)
