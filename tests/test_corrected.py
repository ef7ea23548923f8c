"""The corrected law on Section V (runtime.studies.corrected, docs/corrected-law.md): the
study runs both laws on the reference integrator, and the committed page is its output."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from runtime.studies import corrected

DOC = Path(__file__).resolve().parents[1] / "docs" / "corrected-law.md"


@pytest.fixture(scope="module")
def study():
    return corrected.run_study()


def test_damping_changes_nothing_along_section_v(study):
    laws = study["laws"]
    for tol in ("rtol=1e-10", "rtol=1e-11"):
        paper, corr = laws["paper"][tol], laws["k_b = 1"][tol]
        assert paper["max_abs_damping_b"] == 0 < corr["max_abs_damping_b"] < 1e-2
        assert abs(paper["d_mm"] + 5.356) < 1e-3
        for k in ("d_mm", "beta", "v1_minus_ref_mm_s", "bhat", "chat"):
            assert math.isclose(paper[k], corr[k], rel_tol=1e-6, abs_tol=1e-9), k
        for k in ("rms_tau1_after_1s_1ms", "rms_tau2_after_1s_1ms",
                  "peak_abs_tau1", "peak_abs_tau2"):
            assert math.isclose(paper[k], corr[k], rel_tol=1e-4), k


#: A peak's time is fixed only to where the (flat) maximum changes by less than the
#: solution's error: ~1e-7 s at rtol 1e-10 (measured 8.5e-8 s on the compiled engine,
#: 1.5e-9 s in the SX virtual machine, where the two tolerances took similar steps).
PEAK_TIME_TOL = 2e-7


def _close(k: str, a: float, b: float) -> bool:
    if k.startswith("t_peak"):
        return abs(a - b) <= PEAK_TIME_TOL
    return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-12)


def test_every_reported_figure_has_converged(study):
    """Ten times tighter tolerances and a five times finer output grid move nothing the
    page reports beyond its digits (final theta, ~6.6e-10 rad, sits at atol; the peak
    times to PEAK_TIME_TOL)."""
    for law in study["laws"].values():
        a, b = law["rtol=1e-10"], law["rtol=1e-11"]
        for k, v in a.items():
            if k in ("steps", "theta", "max_abs_damping_b") or isinstance(v, str):
                continue
            assert _close(k, v, b[k]), k
        assert abs(a["theta"] - b["theta"]) < 1e-11
        for name in ("tau1", "tau2"):
            assert math.isclose(a[f"rms_{name}_after_1s_1ms"], a[f"rms_{name}_after_1s_0.2ms"],
                                rel_tol=1e-4)


def test_committed_page_is_the_study(study):
    text = DOC.read_text()
    block = re.search(r"```json corrected_section_v\n(.*?)\n```", text, re.S)
    assert block, "docs/corrected-law.md has no corrected_section_v block; run `make corrected`"
    stated = json.loads(block.group(1))
    for law, by_tol in study["laws"].items():
        for tol, figures in by_tol.items():
            if not isinstance(figures, dict):
                continue
            for k, v in figures.items():
                if k == "steps":
                    continue  # CVODES' step count may differ by a few across machines
                assert _close(k, stated["laws"][law][tol][k], v), (law, tol, k)
