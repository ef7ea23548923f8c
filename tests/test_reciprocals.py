"""Shared reciprocals (derive/reciprocals.py; on in the committed generated/,
``python -m derive --no-share-reciprocals`` to leave the divisions as derived).

The law's repeated divisors get their reciprocal computed once and the divisions
become multiplications: the rewritten function computes the same law to rounding,
with about a tenth of the divisions, and its C (via derive/c_postprocess.py) has no
trace of the copysign marker and still compiles under the strict flags.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from derive.c_postprocess import postprocess_c
from derive.reciprocals import division_count, share_reciprocals

GENERATED = Path(__file__).resolve().parents[1] / "generated"
SERIALIZED = json.loads((GENERATED / "functions.casadi.json").read_text())["functions"]


def _inputs(f: ca.Function, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Points where every divisor of the law is well away from zero."""
    return {f.name_in(i): rng.uniform(0.3, 0.9, f.nnz_in(i)) for i in range(f.n_in())}


@pytest.fixture(scope="module")
def derived_laws(build_tan):
    """The controllers as derived, before the emission passes."""
    from derive.config import DeriveConfig, HFunction
    from derive.controller import build_controller

    lin = build_controller(DeriveConfig(h=HFunction.IDENTITY)).controller
    return {"nhtrack_controller": build_tan.controller, "nhtrack_controller_lin": lin}


@pytest.mark.parametrize("name", ["nhtrack_controller", "nhtrack_controller_lin"])
def test_same_law_fewer_divisions(derived_laws, name):
    f = derived_laws[name]
    g = share_reciprocals(f)
    assert g.name_in() == f.name_in() and g.name_out() == f.name_out()
    assert division_count(f) > 80 and division_count(g) <= division_count(f) // 5
    rng = np.random.default_rng(7)
    for _ in range(20):
        args = _inputs(f, rng)
        a, b = f(**args), g(**args)
        for k in a:
            np.testing.assert_allclose(np.array(b[k]), np.array(a[k]), rtol=1e-12, atol=1e-12)


def test_division_by_constant_becomes_multiplication():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("f", [x, y], [ca.vertcat(x / 3.0, x / y, (x + 1) / y, x / (y + 1))])
    g = share_reciprocals(f)
    assert division_count(g) == 1  # x / (y + 1): a divisor used once stays a division
    out = g(2.0, 5.0)
    np.testing.assert_allclose(np.array(out).ravel(), [2 / 3, 0.4, 0.6, 2 / 6], rtol=1e-15)


def test_marker_is_printed_as_the_reciprocal(tmp_path):
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    g = share_reciprocals(ca.Function("toy", [x, y], [ca.vertcat(x / y, (x * x) / y)]))
    cg = ca.CodeGenerator("toy.c", {"with_header": True})
    cg.add(g)
    cg.generate(str(tmp_path) + "/")
    text = postprocess_c((tmp_path / "toy.c").read_text(), "toy.h")
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    assert "copysign" not in code and code.count("/") == code.count("(1./")
    if shutil.which("cc"):
        (tmp_path / "toy.c").write_text(text)
        subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                        "-Wmissing-prototypes", "-c", str(tmp_path / "toy.c"), "-o",
                        str(tmp_path / "toy.o")], check=True)
    with pytest.raises(ValueError):
        postprocess_c(text.replace("/* Add prefix", "  a0=(a3*copysign(a1,a2));\n/* Add prefix"),
                      "toy.h")


def test_rejects_a_function_that_uses_copysign():
    x = ca.SX.sym("x")
    with pytest.raises(ValueError):
        share_reciprocals(ca.Function("c", [x], [ca.copysign(x, 1 / x)]))


def test_committed_generated_shares_reciprocals(derived_laws):
    man = json.loads((GENERATED / "manifest.json").read_text())
    assert man["emission"]["share_reciprocals"] is True
    for name, f in derived_laws.items():
        committed = ca.Function.deserialize(SERIALIZED[name])
        assert division_count(committed) <= division_count(f) // 5, name
