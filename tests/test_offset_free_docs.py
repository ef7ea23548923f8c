"""docs/offset-free-law.md: its generated blocks are the renderings of their JSON, and say
what the page claims (the full audit: 0 violations, the negative control violated; the
closed loop: the offset-free law without the paper's offsets)."""

from __future__ import annotations

from pathlib import Path

import pytest

PAGE = Path(__file__).resolve().parents[1] / "docs" / "offset-free-law.md"


def _block(text: str, begin: str, end: str) -> str:
    a, b = text.index(begin) + len(begin), text.index(end)
    return text[a:b]


def test_audit_block_is_rendered_from_its_json():
    pytest.importorskip("sympy")
    from derive import offset_free_report as R

    text = PAGE.read_text()
    data = R.stated(text)
    assert _block(text, R.BEGIN, R.END) == "\n" + R.render(data)
    rows = {r["law"]: r for r in data["audit"]}
    law, control = rows["offset_free"], rows["offset_free_negative_control"]
    # The full search: every optimum resolved, none above the law's bound ...
    assert law["n_violations"] == 0 and law["n_resolved"] > 0 and law["worst_excess"] < 0
    assert law["decomposition"]["proj_w"] <= 0 and law["decomposition"]["young_gap"] <= 0
    # ... and the negative control found violated, far above rounding.
    assert control["n_violations"] > 0 and control["worst_excess"] > 1.0
    # The steady states: exact for the offset-free law, not for the leaky law.
    for s in data["steady_states"]:
        if s["law"] == "offset_free":
            assert s["rhs_max"] < 1e-10 and s["state"]["d"] == 0
            assert max(s["eigenvalues_real"]) < 1e-9
        else:
            assert s["rhs_largest"]["entry"] == "bhat" and s["rhs_max"] > 1e-3
    assert 0 < data["cost"]["tan"]["offset_costs"] < 100


def test_sim_block_is_rendered_from_its_json_and_removes_the_offsets():
    from runtime.studies import offset_free as S

    text = PAGE.read_text()
    study = S.stated(text)
    assert _block(text, S.BEGIN, S.END) == "\n" + S.markdown(study)
    assert set(study["cases"]) == {c.name for c in S.CASES}
    for case, laws in study["cases"].items():
        for run, free in laws["offset_free"].items():
            # Compared with the paper's law in continuous time, with the sampled variant
            # (the paper's law with its layer sized for Ts) at 1 kHz.
            rival = laws["paper" if run.startswith("continuous") else "sampled"][run]
            assert free["estimates_inside_box"], (case, run)
            # Where the rival keeps an offset (millimetres on the circles), the
            # offset-free law's late error is orders of magnitude below it, in every run.
            if rival["late_max_abs_d_mm"] > 1e-3:
                assert free["late_max_abs_d_mm"] < 1e-2 * rival["late_max_abs_d_mm"], (case, run)
            assert free["late_max_abs_u_tilde1_mm_s"] < 1e-2, (case, run)
        # The two tolerances agree on the paper's offset where it has one (a converged
        # figure; on the line it is at the tolerance's floor, as the offset-free law's are).
        a, b = (laws["paper"][f"continuous, rtol={r:g}"]["late_max_abs_d_mm"]
                for r in (1e-10, 1e-11))
        if a > 1e-3:
            assert abs(a - b) <= 1e-6 * abs(a), case
