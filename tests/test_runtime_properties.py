"""The Python controller under any input: evaluate, step, kernel() and batch().

Every call gives either a finite result inside the domain (estimates advanced into
[1/l_max, 1/l_min] x [1/r_max, 1/r_min]) or a specific exception: the
``DomainError`` subclass of the first failed check (non-finite input naming its
entry, Ts < 0, the first failing domain margin of the manifest),
``NonFiniteOutputError`` when the law overflows, and ``ValueError`` naming the
input for anything that is not an array of real numbers of the right shape
(empty, mis-shaped, ragged, 3-D, complex, too large for a double). Never a silent
NaN, never another exception type. The expected error is recomputed here from the
manifest's conditions; both backends (compiled and CasADi fall-back) are checked.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from runtime import (
    Backend,
    ControllerParams,
    NonFiniteInputError,
    NonFiniteOutputError,
    SamplePeriodError,
    Status,
)
from runtime.control import artifacts, errors
from runtime.control.controller import Controller

LAYOUT = artifacts.layout()
# The paper's preset with the offset estimates' box open (w_max > 0), so that the
# guard's what margins have an inside (at w_max = 0 the box is the point 0).
PAPER = dataclasses.replace(ControllerParams.paper(), gamma_w=(50.0, 5.0), w_max=(2.0, 0.5))
W1, W2 = PAPER.w_max
CALL = ("q", "v", "est", "ref", "path")
SIZE = {g.name: g.size for g in LAYOUT.inputs}
ENTRIES = {g.name: g.entries for g in LAYOUT.inputs}
(B_L, B_U), (C_L, C_U) = PAPER.estimate_bounds
POINT = {"q": [0.0, 1.0, -0.7328, -0.041], "v": [0.5, 0.1], "est": [0.91, 2.0, 0.0, 0.0],
         "ref": [3.0, 0.0], "path": [0.2, 0.0, 0.0, 0.0]}


@pytest.fixture(scope="module", params=[Backend.COMPILED, Backend.CASADI],
                ids=lambda b: b.value)
def ctrl(request, tmp_path_factory) -> Controller:
    cache = tmp_path_factory.getbasetemp() / "nhtrack-cache"
    return Controller(PAPER, backend=request.param, cache_dir=cache)


# ------------------------------------------------------------------ the oracle


def margins(point: dict) -> list[float]:
    """The manifest's domain conditions as margins (R - |d| > 0, ...), in double."""
    (_, d, theta, beta), (bhat, chat, what1, what2) = point["q"], point["est"]
    p = PAPER
    with np.errstate(all="ignore"):
        return [p.R - abs(d), 1.5707963267948966 - abs(theta), 1.5707963267948966 - abs(beta),
                1.0 - d * point["path"][0], point["ref"][0] - p.eps_v, bhat - 1.0 / p.l_max,
                1.0 / p.l_min - bhat, chat - 1.0 / p.r_max, 1.0 / p.r_min - chat,
                p.w_max[0] - abs(what1), p.w_max[1] - abs(what2)]


def expected_error(point: dict, Ts: float) -> type[Exception] | None:
    """The error class the guard must raise at finite-typed inputs (None: evaluated)."""
    values = [x for g in CALL for x in point[g]] + [Ts]
    if not all(math.isfinite(x) for x in values):
        return NonFiniteInputError
    if not Ts >= 0:
        return SamplePeriodError
    for m, margin in zip(LAYOUT.margins, margins(point), strict=True):
        if not (margin > 0 if m.strict else margin >= 0):
            return errors.MARGIN_ERRORS[m.name]
    return None


def first_nonfinite(point: dict, Ts: float) -> tuple[str, str]:
    for g in CALL:
        for entry, x in zip(ENTRIES[g], point[g], strict=True):
            if not math.isfinite(x):
                return g, entry
    return "Ts", "Ts"


def check_call(ctrl: Controller, point: dict, Ts: float, method: str) -> str:
    """One evaluate/step at ``point``: the result or the error the oracle predicts."""
    Ts = 0.0 if method == "evaluate" else Ts
    want = expected_error(point, Ts)
    try:
        out = (ctrl.evaluate(**point) if method == "evaluate"
               else ctrl.step(**point, Ts=Ts))
    except NonFiniteOutputError:
        assert want is None, f"NonFiniteOutputError where {want.__name__} was due"
        return "NonFiniteOutputError"
    except errors.ControllerError as exc:
        assert type(exc) is want, f"{type(exc).__name__} ({exc}), expected {want}"
        if want is NonFiniteInputError:
            assert (exc.input, exc.entry) == first_nonfinite(point, Ts), str(exc)
        return type(exc).__name__
    assert want is None, f"no error, expected {want.__name__}"
    values = np.array(out)
    assert np.isfinite(values).all(), dict(zip(out._fields, values, strict=True))
    assert B_L <= out.bhat_next <= B_U and C_L <= out.chat_next <= C_U
    assert abs(out.what1_next) <= W1 and abs(out.what2_next) <= W2
    return "ok"


# ------------------------------------------------------------------ strategies

_SPECIAL = [math.nan, -math.nan, math.inf, -math.inf, 0.0, -0.0, 1e300, -1e300,
            1.7976931348623157e308, -1.7976931348623157e308, 5e-324, -5e-324,
            2.2250738585072014e-308, 1e30, math.pi / 2, -math.pi / 2]
_wild = st.one_of(st.sampled_from(_SPECIAL), st.floats(allow_nan=True, allow_infinity=True))

# Inside the domain of PAPER: R = 5, |curv| <= 0.19 so 1 - curv d >= 0.05.
_INSIDE = {"q": [(-100, 100), (-4.99, 4.99), (-1.57, 1.57), (-1.57, 1.57)],
           "v": [(-10, 10), (-10, 10)], "est": [(B_L, B_U), (C_L, C_U), (-W1, W1), (-W2, W2)],
           "ref": [(0.1, 10), (-10, 10)], "path": [(-0.19, 0.19), (-1, 1), (-1, 1), (-1, 1)]}
_POSITIONS = [(g, i) for g in CALL for i in range(SIZE[g])]


@st.composite
def inside(draw) -> dict[str, list[float]]:
    return {g: [draw(st.floats(lo, hi)) for lo, hi in ranges] for g, ranges in _INSIDE.items()}


@st.composite
def points(draw) -> dict[str, list[float]]:
    """Inside the domain with 0-3 entries replaced by NaN, inf, huge, subnormal values."""
    point = draw(inside())
    for g, i in draw(st.lists(st.sampled_from(_POSITIONS), max_size=3)):
        point[g][i] = draw(_wild)
    return point


def _ulps(x: float, n: int) -> float:
    for _ in range(abs(n)):
        x = math.nextafter(x, math.copysign(math.inf, n))
    return x


# The boundary of each domain condition (manifest order), moved by `ulps` inwards.
BOUNDARIES = {
    "d_within_R": lambda p, s, u, k: p["q"].__setitem__(1, s * _ulps(PAPER.R, -u)),
    "theta_within_half_pi": lambda p, s, u, k: p["q"].__setitem__(
        2, s * _ulps(1.5707963267948966, -u)),
    "beta_within_half_pi": lambda p, s, u, k: p["q"].__setitem__(
        3, s * _ulps(1.5707963267948966, -u)),
    # d = s 2^k, so curv = 1/d is exact and 1 - curv d is exactly 0.
    "one_minus_curv_d_positive": lambda p, s, u, k: (
        p["q"].__setitem__(1, s * 2.0 ** k),
        p["path"].__setitem__(0, s * _ulps(2.0 ** -k, -u))),
    "v1_ref_at_least_eps_v": lambda p, s, u, k: p["ref"].__setitem__(0, _ulps(PAPER.eps_v, u)),
    "bhat_above_b_l": lambda p, s, u, k: p["est"].__setitem__(0, _ulps(B_L, u)),
    "bhat_below_b_u": lambda p, s, u, k: p["est"].__setitem__(0, _ulps(B_U, -u)),
    "chat_above_c_l": lambda p, s, u, k: p["est"].__setitem__(1, _ulps(C_L, u)),
    "chat_below_c_u": lambda p, s, u, k: p["est"].__setitem__(1, _ulps(C_U, -u)),
    "what1_within_w_max1": lambda p, s, u, k: p["est"].__setitem__(2, s * _ulps(W1, -u)),
    "what2_within_w_max2": lambda p, s, u, k: p["est"].__setitem__(3, s * _ulps(W2, -u)),
}

_settings = settings(max_examples=150, deadline=None,
                     suppress_health_check=[HealthCheck.too_slow])


# ------------------------------------------------------------------ evaluate, step


def test_boundaries_are_complete():
    assert list(BOUNDARIES) == [m.name for m in LAYOUT.margins]


@_settings
@given(point=points(), Ts=st.one_of(st.floats(0, 10), _wild),
       method=st.sampled_from(["evaluate", "step"]))
def test_evaluate_and_step_any_input(ctrl, point, Ts, method):
    event(check_call(ctrl, point, Ts, method))


@_settings
@given(point=inside(), name=st.sampled_from(list(BOUNDARIES)), sign=st.sampled_from([1, -1]),
       ulps=st.sampled_from([-1, 0, 1]), k=st.integers(-2, 2),
       method=st.sampled_from(["evaluate", "step"]))
def test_domain_boundaries(ctrl, point, name, sign, ulps, k, method):
    """Exactly on each boundary (strict: an error; non-strict: valid), one ulp either side."""
    BOUNDARIES[name](point, sign, ulps, k)
    result = check_call(ctrl, point, 1e-3, method)
    strict = LAYOUT.margins[[m.name for m in LAYOUT.margins].index(name)].strict
    if ulps < 0 or (ulps == 0 and strict):
        assert result == errors.MARGIN_ERRORS[name].__name__
    else:
        assert result in ("ok", "NonFiniteOutputError")  # overflow next to pi/2


# (A numpy complex scalar is not here: numpy converts it with a ComplexWarning.)
_GARBAGE = [None, "1.0", "abc", b"x", 1j, [1.0], (), object(), 10**400, -(10**400),
            np.array([1.0, 2.0])]


@_settings
@given(position=st.sampled_from(_POSITIONS), garbage=st.sampled_from(_GARBAGE),
       method=st.sampled_from(["evaluate", "step"]))
def test_a_non_number_is_a_value_error_naming_the_entry(ctrl, position, garbage, method):
    g, i = position
    point = {k: list(v) for k, v in POINT.items()}
    point[g][i] = garbage
    call = ctrl.evaluate if method == "evaluate" else ctrl.step
    kwargs = {} if method == "evaluate" else {"Ts": 1e-3}
    with pytest.raises(ValueError, match=rf"^{g}\.{ENTRIES[g][i]}=") as info:
        call(**point, **kwargs)
    assert not isinstance(info.value, errors.ControllerError)


@pytest.mark.parametrize("Ts", [None, "0.1", [0.1], np.array([0.1]), 1j, 10**400])
def test_a_non_number_Ts_is_a_value_error(ctrl, Ts):
    with pytest.raises(ValueError, match=r"^Ts="):
        ctrl.step(**POINT, Ts=Ts)


@_settings
@given(g=st.sampled_from(CALL), length=st.integers(0, 7),
       kind=st.sampled_from([list, tuple, np.array]))
def test_a_wrong_length_is_a_value_error_naming_the_input(ctrl, g, length, kind):
    point = dict(POINT)
    point[g] = kind([0.5] * length)
    if length == SIZE[g]:
        check_call(ctrl, {k: list(v) for k, v in point.items()}, 0.0, "evaluate")
        return
    with pytest.raises(ValueError, match=rf"^{g}=.*must be a sequence of {SIZE[g]} numbers"):
        ctrl.evaluate(**point)


@pytest.mark.parametrize("value", [1.0, None, np.float64(2.0), np.zeros((2, 4))])
def test_a_non_sequence_is_a_value_error(ctrl, value):
    with pytest.raises(ValueError, match=r"^q="):
        ctrl.evaluate(**{**POINT, "q": value})


# ------------------------------------------------------------------ kernel


@_settings
@given(point=points(), Ts=st.one_of(st.floats(0, 10), _wild))
def test_kernel_any_input(ctrl, point, Ts):
    k = ctrl.kernel()
    for g in CALL:
        getattr(k, g)[:] = point[g]
    k.Ts[:] = Ts
    status = k()
    want = expected_error(point, Ts)
    outputs = np.concatenate([k.tau, k.est_dot, k.est_next, k.diag])
    event(errors.status_names().get(status, str(status)))
    if status == Status.OK:
        assert want is None and np.isfinite(outputs).all()
        assert B_L <= k.est_next[0] <= B_U and C_L <= k.est_next[1] <= C_U
        assert k.error() is None
        assert k.output().tau1 == k.tau[0]
        return
    err = k.error()
    if status == Status.NONFINITE_OUTPUT:
        assert want is None and isinstance(err, NonFiniteOutputError)
    else:
        assert type(err) is want, (status, err)
        assert np.isnan(outputs).all(), "outputs of a call the guard refused must be NaN"
    with pytest.raises(type(err)):
        k.check()
    with pytest.raises(type(err)):
        k.output()


def test_kernel_before_its_first_run(ctrl):
    k = ctrl.kernel()
    for read in (lambda: k.status, k.error, k.check, k.output):
        with pytest.raises(RuntimeError, match="not been run"):
            read()
    k.q[:] = POINT["q"]
    with pytest.raises(ValueError):
        k.q[:] = [1.0, 2.0, 3.0]
    with pytest.raises(ValueError):
        k.p[0] = 1.0


# ------------------------------------------------------------------ batch


@st.composite
def batch_inputs(draw):
    """N (0-4) points: each input either one row for all (k,) or (N, k); some bad entries."""
    n = draw(st.integers(0, 4))
    rows = [draw(points()) for _ in range(n)]
    shared = draw(st.sets(st.sampled_from(CALL)))
    arrays = {}
    for g in CALL:
        if g in shared:
            row = draw(points())[g]
            arrays[g] = np.array(row)
            for r in rows:
                r[g] = row
        else:
            arrays[g] = np.array([r[g] for r in rows]).reshape(n, SIZE[g])
    ts = [draw(st.one_of(st.floats(0, 1), _wild)) for _ in range(n)]
    arrays["Ts"] = np.array(ts)
    return n, rows, ts, arrays


@_settings
@given(data=batch_inputs())
def test_batch_rows_agree_with_the_oracle(ctrl, data):
    n, rows, ts, arrays = data
    out = ctrl.batch(**arrays)
    assert out.status.shape == (n,) and out.status.dtype == np.int32
    for name, group in (("tau", "tau"), ("est_dot", "est_dot"), ("est_next", "est_next"),
                        ("diag", "diag")):
        assert getattr(out, name).shape == (n, LAYOUT.output(group).size)
    assert out.margins.shape == (n, len(LAYOUT.margins))
    outputs = np.hstack([out.tau, out.est_dot, out.est_next, out.diag])
    for i in range(n):
        want = expected_error(rows[i], ts[i])
        err = out.error(i)
        event("ok" if err is None else type(err).__name__)
        if out.status[i] == Status.OK:
            assert want is None and np.isfinite(outputs[i]).all()
            assert B_L <= out.est_next[i, 0] <= B_U and C_L <= out.est_next[i, 1] <= C_U
            assert out.message(i) == ""
        elif out.status[i] == Status.NONFINITE_OUTPUT:
            assert want is None and isinstance(err, NonFiniteOutputError)
        else:
            assert type(err) is want, (i, out.message(i))
            assert np.isnan(outputs[i]).all()
            assert out.message(i).startswith(f"{want.__name__}: ")
    if n and not out.ok.all():
        with pytest.raises(errors.ControllerError, match=r"^point \d+ "):
            out.raise_for_status()
    else:
        out.raise_for_status()


# Shapes: a valid form, or one of the mis-shapes, per input; N is the number of rows.
_FORMS = ["row", "rows", "scalar", "wide", "narrow", "wide_rows", "3d", "other_n", "empty"]


def _array(form: str, name: str, n: int) -> np.ndarray:
    """``name`` in the shape ``form``, filled with the valid POINT values where they fit."""
    row = list(POINT.get(name, [1e-3]))
    return {"row": lambda: np.array(row), "rows": lambda: np.tile(row, (n, 1)),
            "scalar": lambda: np.array(row[0]), "wide": lambda: np.array([*row, 0.5]),
            "narrow": lambda: np.array(row[:-1]), "wide_rows": lambda: np.tile([*row, 0.5], (n, 1)),
            "3d": lambda: np.tile(row, (n, 1))[..., None],
            "other_n": lambda: np.tile(row, (n + 1, 1)),
            "empty": lambda: np.zeros((0, len(row)))}[form]()


def _shape_verdict(arrays: dict) -> tuple[str | None, int]:
    """(first input the batch must reject, or None; N) by the documented forms:
    (k,) for every point or (N, k); Ts also a number or (N,)."""
    n = None
    for name in (*CALL, "Ts"):
        a, k = arrays[name], SIZE[name]
        if name == "Ts" and a.ndim == 0:  # a number: for every point
            a = a.reshape(1)
        elif name == "Ts" and a.ndim == 1 and a.shape != (1,):  # one period per point
            a = a.reshape(-1, 1)
        if a.shape == (k,):
            continue
        if a.ndim != 2 or a.shape[1] != k or (n is not None and a.shape[0] != n):
            return name, 0
        n = a.shape[0]
    return None, 1 if n is None else n


@settings(max_examples=400, deadline=None)
@given(n=st.integers(0, 3), forms=st.fixed_dictionaries(
    {name: st.sampled_from(_FORMS) for name in (*CALL, "Ts")}))
def test_batch_shapes_are_accepted_or_named(ctrl, n, forms):
    arrays = {name: _array(forms[name], name, n) for name in (*CALL, "Ts")}
    bad, n_rows = _shape_verdict(arrays)
    event("rejected" if bad else f"N = {n_rows}")
    if bad is not None:
        with pytest.raises(ValueError, match=rf"^{bad}: "):
            ctrl.batch(**arrays)
        return
    out = ctrl.batch(**arrays)
    assert out.status.shape == (n_rows,) and out.tau.shape == (n_rows, 2)
    assert (out.status == Status.OK).all() and np.isfinite(out.tau).all()


def test_batch_of_zero_points(ctrl):
    empty = {g: np.zeros((0, SIZE[g])) for g in CALL}
    for arrays in (empty, {**POINT, "q": np.zeros((0, 4))}, {**POINT, "Ts": np.zeros(0)},
                   {**empty, "Ts": np.zeros((0, 1))}):
        out = ctrl.batch(**arrays)
        assert out.status.shape == (0,) and out.tau.shape == (0, 2)
        assert out.diag.shape == (0, LAYOUT.output("diag").size)
        assert out.ok.shape == (0,)
        out.raise_for_status()
        for g in CALL:
            assert out.inputs[g].shape == (0, SIZE[g])


@pytest.mark.parametrize(("change", "message"), [
    ({"q": [[0, 1, 0, 0], [0, 1, 0]]}, r"^q: must be real numbers"),
    ({"v": [np.zeros(2), np.zeros(3)]}, r"^v: must be real numbers"),
    ({"q": np.zeros((2, 2, 4))}, r"^q: shape \(2, 2, 4\), expected \(N, 4\) or \(4,\)"),
    ({"path": np.zeros((3, 3))}, r"^path: shape \(3, 3\), expected \(N, 4\)"),
    ({"est": np.zeros(0)}, r"^est: shape \(0,\), expected \(N, 4\) or \(4,\)"),
    ({"q": np.zeros((2, 4)), "v": np.zeros((3, 2))}, r"^v: 3 rows, other inputs have 2"),
    ({"q": np.zeros((2, 4)), "Ts": np.zeros(3)}, r"^Ts: 3 rows, other inputs have 2"),
    ({"Ts": np.zeros((2, 2))}, r"^Ts: shape \(2, 2\), expected \(N, 1\) or \(1,\)"),
    ({"q": "abcd"}, r"^q: must be real numbers"),
    ({"ref": [1.0, None]}, None),  # None -> NaN: a status, not an exception
    ({"q": np.array([0, 1j, 0, 0])}, r"^q: must be real numbers \(complex values\)"),
    ({"v": [10**400, 0]}, r"^v: must be real numbers \(int too large"),
    ({"Ts": "x"}, r"^Ts: must be real numbers"),
    ({"q": 0.5}, r"^q: shape \(1,\), expected \(N, 4\) or \(4,\)"),
], ids=lambda x: None if isinstance(x, (str, type(None))) else str(list(x)))
def test_batch_bad_input_names_the_input(ctrl, change, message):
    arrays = {**POINT, **change}
    if message is None:
        out = ctrl.batch(**arrays)
        assert out.status.tolist() == [Status.NONFINITE_INPUT]
        assert isinstance(out.error(0), NonFiniteInputError)
        assert f"ref.{ENTRIES['ref'][1]} = nan" in out.message(0)
        return
    with pytest.raises(ValueError, match=message):
        ctrl.batch(**arrays)


@pytest.mark.parametrize("threads", [0, -3, 1, 2, 64])
def test_batch_thread_counts(ctrl, threads):
    arrays = {g: np.tile(POINT[g], (5, 1)) for g in CALL}
    out = ctrl.batch(**arrays, threads=threads)
    assert (out.status == Status.OK).all()
    np.testing.assert_array_equal(out.tau, np.tile(out.tau[0], (5, 1)))


# ------------------------------------------------------------------ parameters


@pytest.mark.parametrize("field", ["l_min", "r_min"])
def test_subnormal_bound_is_rejected(field):
    change = {field: 5e-324, "b0": 1.0} if field == "l_min" else {field: 5e-324, "c0": 3.0}
    with pytest.raises(ValueError, match=rf"^{field}=5e-324: too small, 1/{field} .* finite"):
        dataclasses.replace(PAPER, **change)
