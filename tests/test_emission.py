"""The emission passes (derive/emission.py): shared trigonometry (derive/trig.py), the
C pointer tests hoisted (derive/c_postprocess.py), the C statement order
(derive/c_order.py) and the explicit spills (derive/c_spill.py); shared reciprocals
have their own module (tests/test_reciprocals.py).

Each pass changes how a value is computed, never which value: the rewritten law
agrees with the derived one at seeded points inside the domain to a few ulps, and
the hoisted C reads zeros for a NULL argument and skips a NULL result, as CasADi's
calling convention says.
"""

from __future__ import annotations

import ctypes
import json
import re
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from derive.c_postprocess import hoist_pointer_tests, postprocess_c
from derive.emission import Emission
from derive.sx_replay import count
from derive.trig import libm_calls, share_trig

GENERATED = Path(__file__).resolve().parents[1] / "generated"


def _domain_point(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """A state inside the domain of the paper's parameters."""
    from runtime import ControllerParams

    p = ControllerParams.paper().to_vector()
    return {"q": [rng.uniform(0, 50), rng.uniform(-4, 4), rng.uniform(-1.3, 1.3),
                  rng.uniform(-1.3, 1.3)],
            "v": rng.uniform(-3, 3, 2), "est": [rng.uniform(1 / 1.4, 1 / 0.8),
                                                 rng.uniform(1 / 0.6, 1 / 0.2), 0.0, 0.0],
            "ref": [rng.uniform(0.5, 5), rng.uniform(-1, 1)],
            "path": [rng.uniform(-0.15, 0.15), *rng.normal(0, 0.05, 3)],
            "p": p,
            "Ts": [rng.choice([0.0, 1e-3])]}


def test_share_trig_on_a_toy():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("f", [x, y], [ca.vertcat(ca.tan(x) * y, ca.cos(x), ca.tan(y), ca.sin(x))])
    g = share_trig(f)
    # tan(x) goes (its cos is there), tan(y) stays (no cos(y)); one sin(x), one cos(x).
    assert libm_calls(g) == {"sin": 1, "cos": 1, "tan": 1}
    for xv, yv in [(0.3, -1.2), (-1.4, 0.7), (2.0, 0.1)]:
        np.testing.assert_allclose(np.array(g(xv, yv)).ravel(), np.array(f(xv, yv)).ravel(),
                                   rtol=4e-16, atol=0)


def test_share_trig_on_the_law(build_tan):
    f = build_tan.controller
    g = share_trig(f)
    assert count(f, ca.OP_TAN) == 3 and count(g, ca.OP_TAN) == 0
    calls = libm_calls(g)
    assert calls["sin"] == calls["cos"] == 3  # theta, beta and the argument of h(d)
    rng = np.random.default_rng(21)
    for _ in range(30):
        pt = _domain_point(rng)
        a, b = f(**pt), g(**pt)
        for k in a:
            ref = np.array(a[k]).ravel()
            # Relative to the output's scale: a few ulps of the largest term.
            np.testing.assert_allclose(np.array(b[k]).ravel(), ref,
                                       rtol=1e-12, atol=1e-12 * max(1.0, np.abs(ref).max()))


def test_committed_generated_runs_every_pass(build_tan):
    man = json.loads((GENERATED / "manifest.json").read_text())
    assert man["emission"] == Emission().as_dict()
    fns = json.loads((GENERATED / "functions.casadi.json").read_text())["functions"]
    committed = ca.Function.deserialize(fns["nhtrack_controller"])
    assert "tan" not in libm_calls(committed)
    again = Emission().graph_passes(build_tan.controller)
    assert again.serialize() == committed.serialize()


def test_emission_rejects_a_non_bool():
    with pytest.raises(ValueError, match="share_trig"):
        Emission(share_trig=1)


def _toy_c(tmp_path: Path, hoist: bool) -> Path:
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2)
    f = ca.Function("toy", [x, y], [ca.vertcat(x[0] * y[1], x[2] + 1), x[1] - y[0]],
                    ["x", "y"], ["r0", "r1"])
    cg = ca.CodeGenerator("toy.c", {"with_header": True})
    cg.add(f)
    cg.generate(str(tmp_path) + "/")
    path = tmp_path / "toy.c"
    path.write_text(postprocess_c(path.read_text(), "toy.h", hoist=hoist))
    return path


def test_hoisted_pointer_tests_text(tmp_path):
    text = _toy_c(tmp_path, hoist=True).read_text()
    assert "arg[0]? arg[0][" not in text and "if (res[" not in text
    assert "arg_0 = arg[0] ? arg[0] : casadi_zero_args;" in text
    assert "casadi_zero_args[3] = {0};" in text  # as long as the longest argument read
    (tmp_path / "plain").mkdir()
    plain = _toy_c(tmp_path / "plain", hoist=False).read_text()
    assert "arg[0]? arg[0][" in plain and "if (res[0]!=0)" in plain
    # Idempotent on text without CasADi's per-entry tests.
    assert hoist_pointer_tests(text) == text


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_hoisted_c_keeps_the_null_conventions(tmp_path):
    src = _toy_c(tmp_path, hoist=True)
    lib = tmp_path / "toy.so"
    subprocess.run(["cc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror",
                    "-Wmissing-prototypes", "-shared", "-fPIC", str(src), "-o", str(lib)],
                   check=True)
    so = ctypes.CDLL(str(lib))
    dp, dpp = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.POINTER(ctypes.c_double))
    so.toy.argtypes = [dpp, dpp, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]

    def call(x, y, want0=True, want1=True):
        xa = (ctypes.c_double * 3)(*x) if x is not None else None
        ya = (ctypes.c_double * 2)(*y) if y is not None else None
        r0, r1 = (ctypes.c_double * 2)(7.0, 7.0), (ctypes.c_double * 1)(7.0)
        args = (ctypes.POINTER(ctypes.c_double) * 2)(
            ctypes.cast(xa, dp) if xa else None, ctypes.cast(ya, dp) if ya else None)
        res = (ctypes.POINTER(ctypes.c_double) * 2)(
            ctypes.cast(r0, dp) if want0 else None, ctypes.cast(r1, dp) if want1 else None)
        assert so.toy(args, res, None, None, 0) == 0
        return list(r0), list(r1)

    assert call([2, 3, 4], [5, 6]) == ([12.0, 5.0], [-2.0])
    assert call(None, [5, 6]) == ([0.0, 1.0], [-5.0])      # a NULL argument reads zeros
    assert call([2, 3, 4], None) == ([0.0, 5.0], [3.0])
    assert call([2, 3, 4], [5, 6], want0=False) == ([7.0, 7.0], [-2.0])  # NULL: not written
    assert call([2, 3, 4], [5, 6], want1=False) == ([12.0, 5.0], [7.0])


def test_larger_operand_first_keeps_every_statement():
    from derive.c_order import reorder_body

    body = ["  casadi_real a0, a1, a2;",
            "  a0=arg[0]? arg[0][0] : 0;", "  a1=arg[0]? arg[0][1] : 0;",
            "  a2=(a0*a1);", "  a0=(a0+a2);", "  a1=casadi_sq(a2);",
            "  if (res[0]!=0) res[0][0]=a1;", "  a0=(a0-a1);",
            "  if (res[0]!=0) res[0][1]=a0;", "  return 0;"]
    new = reorder_body(body)
    strip = [re.sub(r"\ba\d+\b", "a", line) for line in new[1:]]
    assert sorted(strip) == sorted(re.sub(r"\ba\d+\b", "a", line) for line in body[1:])
    assert new != body and new[-1] == "  return 0;"
    # A body with a statement of another form is left alone.
    other = body[:3] + ["  casadi_copy(arg[1], 2, w0);"] + body[3:]
    assert reorder_body(other) == other


def test_larger_operand_first_takes_the_larger_output_first():
    """res[0][0] needs one operation, res[0][1] three: the larger is evaluated (and
    written) first, whatever CasADi's output order."""
    from derive.c_order import reorder_body

    body = ["  casadi_real a0, a1, a2;",
            "  a0=arg[0]? arg[0][0] : 0;", "  a1=casadi_sq(a0);",
            "  if (res[0]!=0) res[0][0]=a1;", "  a1=arg[0]? arg[0][1] : 0;",
            "  a2=(a0*a1);", "  a2=(a2+a1);", "  a2=sin(a2);",
            "  if (res[0]!=0) res[0][1]=a2;", "  return 0;"]
    new = reorder_body(body)
    writes = [line.split("]=")[0] for line in new if line.startswith("  if (res")]
    assert writes == ["  if (res[0]!=0) res[0][1", "  if (res[0]!=0) res[0][0"]
    # The order for explicitly spilled bodies: the output needing fewer new statements.
    new = reorder_body(body, outputs="fewest_new")
    writes = [line.split("]=")[0] for line in new if line.startswith("  if (res")]
    assert writes == ["  if (res[0]!=0) res[0][0", "  if (res[0]!=0) res[0][1"]
    with pytest.raises(ValueError, match="outputs"):
        reorder_body(body, outputs="random")


def test_explicit_spills_need_the_hoisted_pointers():
    with pytest.raises(ValueError, match="explicit_spills"):
        Emission(hoist_pointer_tests=False)
    assert not Emission(hoist_pointer_tests=False, explicit_spills=False).explicit_spills
    with pytest.raises(ValueError, match="spill_registers"):
        postprocess_c("", "x.h", hoist=False, spill_registers=8)


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_explicit_spills_keep_every_value(tmp_path):
    """A function with more live values than 4 variables hold, spilled explicitly: at
    most 4 scalar variables, the slots used, and the values CasADi's VM gives, bit for
    bit (inputs read again after eviction, constants, a libm call, an input as output)."""
    x = ca.SX.sym("x", 6)
    terms = [x[i] * x[(i + 1) % 6] + 0.3 * i for i in range(6)]
    acc = ca.sin(terms[0] * terms[1]) / (1.7 + terms[2] ** 2)
    for t in terms[3:]:
        acc = acc * t - terms[0] / (t + 2.5)
    f = ca.Function("spilly", [x], [ca.vertcat(acc, terms[4] * acc, x[2]), sum(terms)],
                    ["x"], ["r0", "r1"])
    cg = ca.CodeGenerator("spilly.c", {"with_header": True})
    cg.add(f)
    cg.generate(str(tmp_path) + "/")
    path = tmp_path / "spilly.c"
    text = postprocess_c(path.read_text(), "spilly.h", spill_registers=4)
    path.write_text(text)
    body = text[text.index("static int casadi_f0"):]
    body = body[:body.index("\n}\n")]
    assert re.search(r"^  casadi_real a0, a1, a2, a3;$", body, re.M)
    assert "spill0[" in body and "(const volatile casadi_real*)arg_0" in body
    lib = tmp_path / "spilly.so"
    subprocess.run(["cc", "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror",
                    "-pedantic", "-shared", "-fPIC", str(path), "-o", str(lib), "-lm"],
                   check=True)
    ext = ca.external("spilly", str(lib))
    rng = np.random.default_rng(3)
    for _ in range(50):
        arg = rng.normal(0, 2, 6)
        for a, b in zip(f.call([arg]), ext.call([arg]), strict=True):
            assert np.array_equal(np.array(a).view(np.int64), np.array(b).view(np.int64))


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_committed_c_is_the_serialized_law_bit_for_bit(tmp_path):
    """The C passes (order, hoisting) change no value: the committed C against CasADi's
    virtual machine on the serialized function, at random points in and out of the
    domain, bit for bit."""
    lib = tmp_path / "law.so"
    subprocess.run(["cc", "-std=c99", "-O2", "-ffp-contract=off", "-shared", "-fPIC",
                    str(GENERATED / "nhtrack_controller.c"), "-o", str(lib), "-lm"], check=True)
    f = ca.Function.deserialize(json.loads(
        (GENERATED / "functions.casadi.json").read_text())["functions"]["nhtrack_controller"])
    ext = ca.external("nhtrack_controller", str(lib))
    rng = np.random.default_rng(5)
    for _ in range(200):
        args = [rng.normal(0, 2, f.nnz_in(i)) for i in range(f.n_in())]
        for a, b in zip(f.call(args), ext.call(args), strict=True):
            a, b = np.array(a).ravel(), np.array(b).ravel()
            assert np.array_equal(a.view(np.int64), b.view(np.int64)) or np.array_equal(
                a, b, equal_nan=True)
