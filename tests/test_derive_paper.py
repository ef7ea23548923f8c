"""The paper's printed formulas against the derivation (50 digits, random gains, k2 != k3).

The findings asserted here are the ones written in docs/derivation-report.md; the
last test checks that the report states exactly these findings.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from derive.crosscheck import dV4_identity, paper_crosscheck

REPORT = Path(__file__).resolve().parents[1] / "docs" / "derivation-report.md"

#: name -> (agrees for random gains, agrees when k2 == k3)
EXPECTED = {
    "alpha4": (True, True),
    "dz3/dt": (True, True),
    "dz4/dt": (False, True),
    "zeta2": (True, True),
    "Pi": (True, True),
    "alpha5": (False, True),
    "Lambda1": (False, False),
}


@pytest.fixture(scope="module")
def findings(bs_tan):
    from derive.config import car_bounds
    from derive.step4 import derive_torque_law

    tl = derive_torque_law(bs_tan, car_bounds())
    return {f.name: f for f in paper_crosscheck(bs_tan, tl.Lambda_derived[0],
                                                 tl.Lambda_paper[0], n=6)}


@pytest.mark.parametrize("name", list(EXPECTED))
def test_printed_formula_finding(findings, name):
    f = findings[name]
    assert (f.agrees_for_random_gains, f.agrees_when_k2_equals_k3) == EXPECTED[name]
    # Where they differ, the difference is exactly the stated closed form.
    assert f.difference_explained, f.difference


def test_backstepping_identity_dV4(bs_tan):
    """dV4/dt along (3) with u1 = v1*, u2 = alpha5 equals the claimed form to 50 digits."""
    assert dV4_identity(bs_tan, n=4) < 1e-40


def test_report_states_these_findings():
    text = REPORT.read_text()
    block = re.search(r"```json findings\n(.*?)\n```", text, re.S)
    assert block, "docs/derivation-report.md has no findings block; run `make report`"
    stated = {f["name"]: (f["agrees_for_random_gains"], f["agrees_when_k2_equals_k3"])
              for f in json.loads(block.group(1))}
    assert stated == EXPECTED
