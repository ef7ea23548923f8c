"""``derive_s``: the wall time of a warm ``make derive`` (``python -m derive --out DIR``).

Each run is a fresh interpreter (the derivation caches within a process), writing into
a temporary directory: the command of the Makefile's ``derive`` target, so the figure
includes the interpreter, the imports and writing every file. The first run warms the
file cache and is not counted.
"""

from __future__ import annotations

import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _run(out: Path) -> tuple[float, float, float]:
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "derive", "--out", str(out)], check=True,
                          capture_output=True, text=True, cwd=REPO)
    wall = time.perf_counter() - t0
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    gen = float(proc.stdout.rsplit("derive: wrote", 1)[1].split(" in ")[1].split()[0])
    return wall, gen, cpu


def measure(repeat: int) -> dict:
    """``derive_s`` (median wall), the generation alone and the CPU time of the process
    (on a busy machine the wall time is the CPU time plus the wait for a core)."""
    runs = []
    with tempfile.TemporaryDirectory(prefix="nhtrack-derive-") as tmp:
        _run(Path(tmp) / "warm")
        runs = [_run(Path(tmp) / f"run{i}") for i in range(repeat)]
    return {"derive_s": statistics.median(r[0] for r in runs),
            "derive_generate_s": statistics.median(r[1] for r in runs),
            "derive_cpu_s": statistics.median(r[2] for r in runs),
            "derive_runs_s": [r[0] for r in runs]}
