"""``derive_s``: the wall time of a warm ``make derive`` (``python -m derive --out DIR``).

Each run is a fresh interpreter (the derivation caches within a process), writing into
a temporary directory: the command of the Makefile's ``derive`` target, so the figure
includes the interpreter, the imports and writing every file. The first run warms the
file cache and is not counted.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _run(out: Path) -> tuple[float, float]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "derive", "--out", str(out)], check=True,
                          capture_output=True, text=True, cwd=REPO)
    wall = time.perf_counter() - t0
    gen = float(proc.stdout.rsplit("derive: wrote", 1)[1].split(" in ")[1].split()[0])
    return wall, gen


def measure(repeat: int) -> dict:
    walls, gens = [], []
    with tempfile.TemporaryDirectory(prefix="nhtrack-derive-") as tmp:
        _run(Path(tmp) / "warm")
        for i in range(repeat):
            wall, gen = _run(Path(tmp) / f"run{i}")
            walls.append(wall)
            gens.append(gen)
    return {"derive_s": statistics.median(walls), "derive_generate_s": statistics.median(gens),
            "derive_runs_s": walls}
