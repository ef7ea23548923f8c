"""Adversarial audit of (15) (derive.audit_search): the short seeded search.

``make audit`` runs the full search (out/audit/audit.json); here a few IPOPT starts
over two families must already find what it finds: the paper's law violates (15),
by a margin far above the precision filter, and R_b (with the printed Lambda_1 also
R_lambda) accounts for all of it.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from derive import audit_search as A
from derive.audit import closed_loop_function, paper_params
from derive.mp_eval import exact_constant, mp_evaluate

REPORT = Path(__file__).resolve().parents[1] / "docs" / "derivation-report.md"


@pytest.fixture(scope="module")
def quick_paper(build_tan):
    return A._jsonable(A.run_audit(A.SearchSettings.quick(), laws=[A.paper_law()],
                                   build=build_tan))


def test_mp_replay_agrees_with_double_at_ordinary_states(build_tan):
    # Away from the edges double resolves everything: the 50-digit replay of the same
    # SX graph must agree closely, or the replay is not the same function.
    f = closed_loop_function(build_tan)
    pp = paper_params(0.0)
    p = [pp[n] for n in build_tan.params]
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = [0.0, rng.uniform(-2, 2), rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8)]
        args = [q, [rng.uniform(1, 4), rng.uniform(-1, 1)], [0.9, 2.1], [3.0, 0.2],
                [0.2, 0.01, -0.01, 0.003], p, [1.0, 1.0, 0.05, 1.3, 0.4, 0.0]]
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


def test_a_law_and_its_bound_are_configuration(build_tan):
    # A law whose claimed bound covers |R_b| passes; the same with only half of R_b
    # covered fails. Exactly how the corrected law (1/(4 k_b)) and its negative
    # control plug in, without the k_b parameter this build may not have.
    settings = replace(A.SearchSettings.quick(), n_top=0)
    covered = A.Law("covered", extra_bound=lambda n: ca.fabs(n["R_b"]), lambda_forms=(0.0,))
    half = A.Law("half", extra_bound=lambda n: n["R_b"] / 2, lambda_forms=(0.0,))
    res = {e["law"]: e for e in A.run_audit(settings, [covered, half], build_tan)["results"]}
    assert res["covered"]["n_violations"] == 0
    assert res["half"]["n_violations"] > 0


def test_law_configuration_errors_name_the_problem(build_tan):
    with pytest.raises(ValueError, match="not_a_param"):
        A.base_parameters(build_tan, 0.0, A.Law("x", overrides={"not_a_param": 1.0}))
    with pytest.raises(ValueError, match="lambda_forms"):
        A.Law("x", lambda_forms=(0.5,))
    names = [law.name for law in A.default_laws(build_tan)]
    assert names[0] == "paper"
    assert names == (["paper", "corrected", "negative_control"] if "k_b" in build_tan.params
                     else ["paper"])


def test_report_states_the_adversarial_audit():
    block = re.search(r"```json adversarial\n(.*?)\n```", REPORT.read_text(), re.S)
    assert block, "docs/derivation-report.md has no adversarial block; run `make derive`"
    stated = {e["lambda_form"]: e for e in json.loads(block.group(1))}
    assert set(stated) == {"derived", "paper"}
    for e in stated.values():
        assert e["law"] == "paper" and e["n_violations"] > 0 and e["worst_excess"] > 0
        assert e["decomposition"]["excess_minus_residuals"] < 0
        assert e["residuals_subtracted"]["n_violations"] == 0
