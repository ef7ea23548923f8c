"""Lyapunov audit of Step 4 (dV5/dt along the true closed loop vs the bound (15)).

Asserts the findings of docs/derivation-report.md: the uncovered terms exist
(their size is far from zero), yet no sampled state violates (15); and the audit
detects a violation when the bound is made too strong (negative control).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from derive.audit import lyapunov_audit

REPORT = Path(__file__).resolve().parents[1] / "docs" / "derivation-report.md"


@pytest.mark.parametrize("lambda_paper", [0.0, 1.0])
def test_bound_15_holds_at_sampled_states(build_tan, lambda_paper):
    res = lyapunov_audit(n=400, lambda_paper=lambda_paper, build=build_tan)
    assert res.violations == 0
    # The uncovered (b - bhat) u~1 L_g3 V4 term is real, not a rounding artefact.
    assert res.max_residual_b > 1.0
    if lambda_paper:
        assert res.max_residual_lambda > 1.0  # printed Lambda_1 leaves a term
    else:
        assert res.max_residual_lambda == 0.0  # derived Lambda_1 cancels exactly


def test_audit_detects_a_bound_that_is_too_strong(build_tan):
    res = lyapunov_audit(n=600, build=build_tan, drop_constant=True)
    assert res.violations > 0


def test_report_states_the_audit():
    block = re.search(r"```json audit\n(.*?)\n```", REPORT.read_text(), re.S)
    assert block, "docs/derivation-report.md has no audit block; run `make report`"
    stated = json.loads(block.group(1))
    assert [a["violations"] for a in stated["audits"]] == [0, 0]
    assert stated["negative_control"]["violations"] > 0
