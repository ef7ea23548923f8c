"""Adversarial audit of (15) (derive.audit_search): the short seeded search.

``make audit`` runs the full search (out/audit/audit.json); here a few IPOPT starts
over two families must already find what it finds: the paper's law violates (15),
by a margin far above the precision filter, and R_b (with the printed Lambda_1 also
R_lambda) accounts for all of it; the corrected law (R_b damping k_b, bound (15) +
1/(4 k_b)) is never above its bound; its negative control (k_b = 0.1, constant
halved to 1/(8 k_b)) is.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from derive import audit_search as A
from derive.audit import closed_loop_function
from derive.mp_eval import exact_constant, mp_evaluate

REPORT = Path(__file__).resolve().parents[1] / "docs" / "derivation-report.md"


@pytest.fixture(scope="module")
def quick_corrected(build_tan):
    assert "k_b" in build_tan.params
    laws = [A.corrected_law(), A.negative_control_law()]
    res = A._jsonable(A.run_audit(A.SearchSettings.quick(), laws=laws, build=build_tan))
    return {e["law"]: e for e in res["results"]}


@pytest.fixture(scope="module")
def quick_paper(build_tan):
    return A._jsonable(A.run_audit(A.SearchSettings.quick(), laws=[A.paper_law()],
                                   build=build_tan))


def test_mp_replay_agrees_with_double_at_ordinary_states(build_tan):
    # Away from the edges double resolves everything: the 50-digit replay of the same
    # SX graph must agree closely, or the replay is not the same function.
    f = closed_loop_function(build_tan)
    p = A.base_parameters(build_tan, 0.0, A.corrected_law())  # k_b = 1: the damping too
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = [0.0, rng.uniform(-2, 2), rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8)]
        args = [q, [rng.uniform(1, 4), rng.uniform(-1, 1)], [0.9, 2.1, 0.0, 0.0], [3.0, 0.2],
                [0.2, 0.01, -0.01, 0.003], p, [1.0, 1.0, 0.05, 1.3, 0.4, 0.0], [0.0, 0.0],
                [0.0, 0.0]]
        double = [float(x) for x in f(*args)]
        exact = [float(x[0]) for x in mp_evaluate(f, args)]
        np.testing.assert_allclose(double, exact, rtol=1e-9, atol=1e-12)


def test_exact_constants_are_restored():
    import mpmath

    with mpmath.workdps(50):
        for c, exact in [(math.pi / 2, mpmath.pi / 2), (1 / math.pi**2, 1 / mpmath.pi**2),
                         (1.2785, mpmath.mpf(12785) / 10000), (0.1, mpmath.mpf(1) / 10)]:
            assert abs(exact_constant(c) - exact) < mpmath.mpf(10) ** -48 * abs(exact)
        # Neither a short rational nor one times a power of pi: kept as the double.
        assert exact_constant(0.7328123456789) == mpmath.mpf(0.7328123456789)


def test_paper_law_violates_15_and_R_b_accounts_for_it(quick_paper):
    json.dumps(quick_paper)  # audit.json is plain JSON
    entries = {e["lambda_form"]: e for e in quick_paper["results"]}
    assert set(entries) == {"derived", "paper"}
    for e in entries.values():
        for key in ("law", "lambda_form", "n_starts", "worst_excess", "worst_state"):
            assert key in e
        assert e["law"] == "paper" and e["n_starts"] == 8
        # A violation, resolved (double agrees with 50 digits), far above rounding:
        # the quick search already finds dV5/dt - RHS(15) > 1e3.
        assert e["n_violations"] > 0 and e["worst_excess"] > 1e3
        assert math.isclose(e["mp_check_70_digits"], e["worst_excess"], rel_tol=1e-12)
        dec = e["decomposition"]
        assert dec["excess_minus_residuals"] < 0  # R_b + R_lambda is all it misses
        assert dec["slack"] > 0
        # ... and searched adversarially with R_b + R_lambda added to the bound,
        # nothing is left.
        assert e["residuals_subtracted"]["n_violations"] == 0
        assert e["residuals_subtracted"]["worst_excess"] < 0
    # With the derived Lambda_1 the whole violation is R_b.
    assert entries["derived"]["decomposition"]["R_lambda"] == 0
    assert entries["derived"]["decomposition"]["excess_minus_R_b"] < 0


def test_law_configuration_errors_name_the_problem(build_tan):
    with pytest.raises(ValueError, match="not_a_param"):
        A.base_parameters(build_tan, 0.0, A.Law("x", overrides={"not_a_param": 1.0}))
    with pytest.raises(ValueError, match="lambda_forms"):
        A.Law("x", lambda_forms=(0.5,))
    names = [law.name for law in A.default_laws(build_tan)]
    assert names == ["paper", "corrected", "negative_control", "offset_free",
                     "offset_free_negative_control"]


def test_report_states_the_adversarial_audit():
    block = re.search(r"```json adversarial\n(.*?)\n```", REPORT.read_text(), re.S)
    assert block, "docs/derivation-report.md has no adversarial block; run `make report`"
    stated = {e["lambda_form"]: e for e in json.loads(block.group(1))}
    assert set(stated) == {"derived", "paper"}
    for e in stated.values():
        assert e["law"] == "paper" and e["n_violations"] > 0 and e["worst_excess"] > 0
        assert e["decomposition"]["excess_minus_residuals"] < 0
        assert e["residuals_subtracted"]["n_violations"] == 0


def _decomposition_adds_up(e):
    dec = e["decomposition"]
    total = dec["R_b"] + dec["R_lambda"] + dec["damping"] - dec["slack"]
    assert math.isclose(total, e["worst_excess"], rel_tol=1e-9, abs_tol=1e-12)
    assert math.isclose(dec["slack"], dec["slack15"] + dec["extra_bound"], rel_tol=1e-12,
                        abs_tol=1e-15)


def test_corrected_law_search_finds_no_state_above_its_bound(quick_corrected):
    e = quick_corrected["corrected"]
    assert e["lambda_form"] == "derived" and e["n_starts"] == 8
    # Every optimum resolved in 50 digits, none above (15) + 1/(4 k_b) ...
    assert e["n_resolved"] == e["n_starts"] and e["n_violations"] == 0
    # ... and the search came close to it (seeded: -0.0295), so it was not far off.
    assert -0.1 < e["worst_excess"] < 0
    dec = e["decomposition"]
    # The damping is named and negative, R_b is positive there, and Young's
    # inequality holds: R_b + damping <= 1/(4 k_b); the rest is (15)'s own slack.
    assert dec["damping"] < 0 < dec["R_b"]
    assert dec["young_gap"] <= 0 and dec["slack15"] >= 0
    assert dec["R_lambda"] == 0
    k_b = e["worst_state"]["p_k_b"]
    assert 0.1 <= k_b <= 10 and math.isclose(dec["extra_bound"], 1 / (4 * k_b), rel_tol=1e-9)
    _decomposition_adds_up(e)


def test_negative_control_finds_a_violation(quick_corrected):
    e = quick_corrected["negative_control"]
    assert e["lambda_form"] == "derived" and e["n_starts"] == 8
    assert e["n_violations"] >= 1 and e["worst_excess"] > 0.01  # seeded: 0.0549
    assert math.isclose(e["mp_check_70_digits"], e["worst_excess"], rel_tol=1e-9)
    dec = e["decomposition"]
    # The claimed constant 1/(8 k_b) = 1.25 at k_b = 0.1; Young's inequality allows
    # R_b + damping up to 1/(4 k_b) = 2.5, so the gap is at most 1.25 -- and the
    # search reaches most of it (seeded: 1.21) where (15) has less slack left.
    assert e["worst_state"]["p_k_b"] == pytest.approx(0.1)
    assert dec["extra_bound"] == pytest.approx(1.25)
    assert 1.0 < dec["young_gap"] <= 1.25
    assert dec["damping"] < 0 and dec["R_lambda"] == 0
    _decomposition_adds_up(e)


def test_report_states_the_corrected_law_and_its_cost():
    text = REPORT.read_text()
    block = re.search(r"```json corrected\n(.*?)\n```", text, re.S)
    assert block, "docs/derivation-report.md has no corrected block; run `make report`"
    stated = {e["law"]: e for e in json.loads(block.group(1))}
    assert set(stated) == {"corrected", "negative_control"}
    assert stated["corrected"]["n_violations"] == 0 and stated["corrected"]["worst_excess"] < 0
    assert stated["corrected"]["decomposition"]["young_gap"] <= 0
    assert stated["negative_control"]["n_violations"] > 0
    assert stated["negative_control"]["worst_excess"] > 0
    assert "1/(4 k_b)" in text and "does not cover" in text
    cost = re.search(r"```json correction_cost\n(.*?)\n```", text, re.S)
    assert cost, "docs/derivation-report.md has no correction_cost block; run `make report`"
    cost = json.loads(cost.group(1))
    for h in ("tan", "identity"):
        c = cost["instructions"][h]
        assert 0 < c["damping_costs"] == c["with_damping"] - c["without_damping"] < 50
