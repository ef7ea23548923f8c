"""The runtime controller: compiled, CasADi fall-back and batch agree; the domain guard.

Numbers, not shapes: every path is compared at seeded random points inside the
domain, and each domain condition is pushed over its boundary on its own.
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
    DomainError,
    HFunction,
    LambdaForm,
    LawVariant,
    NonFiniteInputError,
    NonFiniteOutputError,
    SamplePeriodError,
    Status,
    random_inputs,
)
from runtime.control import artifacts, errors
from runtime.control.controller import Controller

LAYOUT = artifacts.layout()
PAPER = ControllerParams.paper()
CALL = ("q", "v", "est", "ref", "path")
# A valid point: the paper's initial state with the robot moving, on the circle R = 5.
POINT = {"q": (0.0, 1.0, -0.7328, -0.041), "v": (0.5, 0.1), "est": (0.91, 2.0, 0.0, 0.0),
         "ref": (3.0, 0.0), "path": (0.2, 0.0, 0.0, 0.0)}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("nhtrack-cache")


@pytest.fixture(scope="module", params=list(HFunction), ids=lambda h: h.value)
def pair(request, cache):
    """(compiled, CasADi) controllers for one h."""
    compiled = Controller(PAPER, request.param, backend=Backend.COMPILED, cache_dir=cache)
    fallback = Controller(PAPER, request.param, backend=Backend.CASADI)
    return compiled, fallback


@pytest.fixture(scope="module")
def ctrl(cache):
    return Controller(PAPER, backend=Backend.COMPILED, cache_dir=cache)


def _kernel_rows(controller, points):
    """All outputs and the status per point through one kernel."""
    k = controller.kernel()
    rows, status = [], []
    for i in range(len(points["q"])):
        for name in CALL:
            getattr(k, name)[:] = points[name][i]
        status.append(k())
        rows.append(np.concatenate([k.tau, k.est_dot, k.est_next, k.diag]))
    return np.array(rows), np.array(status)


def _batch_rows(out):
    return np.hstack([out.tau, out.est_dot, out.est_next, out.diag])


def _assert_close(a, b):
    """|a - b| <= 1e-12 |b| per entry; entries passing through zero get a floor of
    1e-12 times their column's largest |b|."""
    tol = np.maximum(1e-12 * np.abs(b), 1e-12 * np.max(np.abs(b), axis=0, keepdims=True))
    excess = np.abs(a - b) - tol
    assert np.all(excess <= 0), f"worst excess over 1e-12 relative: {excess.max():.3g}"


def test_compiled_fallback_and_batch_agree(pair):
    compiled, fallback = pair
    pts = random_inputs(PAPER, 300, np.random.default_rng(1))
    ref, status = _kernel_rows(compiled, pts)
    assert np.all(status == Status.OK)
    fb, fb_status = _kernel_rows(fallback, pts)
    assert np.all(fb_status == Status.OK)
    _assert_close(fb, ref)
    for threads in (1, 2):
        out = compiled.batch(**pts, threads=threads)
        assert np.all(out.ok)
        _assert_close(_batch_rows(out), ref)
    out = fallback.batch(**pts)
    assert np.all(out.ok)
    _assert_close(_batch_rows(out), ref)


def test_batch_splits_across_threads_identically(ctrl):
    pts = random_inputs(PAPER, 10_000, np.random.default_rng(2))
    one, two = ctrl.batch(**pts, threads=1), ctrl.batch(**pts, threads=2)
    np.testing.assert_array_equal(_batch_rows(one), _batch_rows(two))
    np.testing.assert_array_equal(one.status, two.status)


def test_evaluate_matches_kernel_and_names_fields(ctrl):
    out = ctrl.evaluate(**POINT)
    k = ctrl.kernel()
    for name in CALL:
        getattr(k, name)[:] = POINT[name]
    assert k() == Status.OK
    np.testing.assert_array_equal(out.tau, k.tau)
    assert (out.bhat_dot, out.chat_dot, out.what1_dot, out.what2_dot) == tuple(k.est_dot)
    diag = LAYOUT.output("diag").entries
    assert list(out.diag) == list(diag)
    for i, name in enumerate(diag):
        assert getattr(out, name) == k.diag[i]
    assert out == k.output()


def test_step_advances_estimates_with_projection(ctrl, cache):
    lo, hi = PAPER.estimate_box
    paper_law = Controller(PAPER.with_variant(LawVariant.PAPER), backend=Backend.COMPILED,
                           cache_dir=cache)
    cont = ctrl.evaluate(**POINT)
    np.testing.assert_array_equal(cont.est_next, POINT["est"])  # Ts = 0: unchanged
    np.testing.assert_array_equal(paper_law.evaluate(**POINT).tau, cont.tau)
    for Ts in (1e-3, 0.1, 10.0, 1e6):
        for c in (ctrl, paper_law):
            out = c.step(**POINT, Ts=Ts)
            expected = np.clip(np.array(POINT["est"]) + Ts * out.est_dot, lo, hi)
            np.testing.assert_allclose(out.est_next, expected, rtol=1e-15)
        # The paper's law ignores Ts; the default (sampled) widens its boundary layer.
        np.testing.assert_array_equal(paper_law.step(**POINT, Ts=Ts).tau, cont.tau)
        sampled = ctrl.step(**POINT, Ts=Ts)
        assert min(sampled.delta2_eff1, sampled.delta2_eff2) >= PAPER.delta2


def test_lambda_form_and_h_change_the_law(cache):
    base = Controller(PAPER, cache_dir=cache).evaluate(**POINT)
    paper_lambda = Controller(dataclasses.replace(PAPER, lambda_form=LambdaForm.PAPER),
                              cache_dir=cache).evaluate(**POINT)
    identity = Controller(PAPER, HFunction.IDENTITY, cache_dir=cache).evaluate(**POINT)
    assert not np.allclose(base.tau, paper_lambda.tau)
    assert base.z2 != identity.z2 and identity.z2 == POINT["q"][1]  # z2 = h(d) = d


def test_offset_free_variant_adapts_what_inside_its_box(cache):
    # The offset estimates move by -gamma_w u~ (Ts = 0) and stay in their box at a step.
    params = PAPER.with_variant(LawVariant.OFFSET_FREE)
    c = Controller(params, backend=Backend.COMPILED, cache_dir=cache)
    est = params.initial_estimates()
    out = c.evaluate(**{**POINT, "est": est})
    np.testing.assert_array_equal(out.est_dot[2:], -np.array(params.gamma_w)
                                  * np.array([out.u_tilde1, out.u_tilde2]))
    lo, hi = params.estimate_box
    for Ts in (1e-3, 0.01, 10.0):
        nxt = c.step(**{**POINT, "est": est}, Ts=Ts).est_next
        assert np.all((lo <= nxt) & (nxt <= hi))
    # At the box's edge with the rate pointing out, the sliding projection holds it.
    edge = est.copy()
    edge[2] = np.sign(out.est_dot[2]) * params.w_max[0]
    held = c.evaluate(**{**POINT, "est": edge})
    assert held.what_cut1 == 1 and held.est_dot[2] == 0


# Each condition, pushed over its boundary alone: (input, index, value, margin name).
VIOLATIONS = [
    ("q", 1, 5.0, "d_within_R"),
    ("q", 1, -7.0, "d_within_R"),
    ("q", 2, math.pi / 2, "theta_within_half_pi"),
    ("q", 2, -2.0, "theta_within_half_pi"),
    ("q", 3, math.pi / 2, "beta_within_half_pi"),
    ("path", 0, 1.0, "one_minus_curv_d_positive"),
    ("ref", 0, 0.0999, "v1_ref_at_least_eps_v"),
    ("ref", 0, -3.0, "v1_ref_at_least_eps_v"),
    ("est", 0, 0.7, "bhat_above_b_l"),
    ("est", 0, 1.26, "bhat_below_b_u"),
    ("est", 1, 1.6, "chat_above_c_l"),
    ("est", 1, 5.01, "chat_below_c_u"),
    ("est", 2, 1e-9, "what1_within_w_max1"),  # w_max = 0 unless the offset-free law
    ("est", 3, -0.5, "what2_within_w_max2"),
]


def _with(name, index, value):
    point = {k: list(v) for k, v in POINT.items()}
    point[name][index] = value
    return point


def test_every_margin_has_its_own_error_class():
    names = [m.name for m in LAYOUT.margins]
    assert set(errors.MARGIN_ERRORS) == set(names)
    classes = list(errors.MARGIN_ERRORS.values())
    assert len(set(classes)) == len(classes)
    assert {v[3] for v in VIOLATIONS} == set(names)
    assert all(issubclass(c, DomainError) and issubclass(c, ValueError) for c in classes)


@pytest.mark.parametrize(("name", "index", "value", "margin"), VIOLATIONS,
                         ids=[f"{v[3]}:{v[0]}[{v[1]}]={v[2]}" for v in VIOLATIONS])
def test_each_domain_condition_raises_its_error(pair, name, index, value, margin):
    point = _with(name, index, value)
    k = LAYOUT.margins.index(next(m for m in LAYOUT.margins if m.name == margin))
    cls = errors.MARGIN_ERRORS[margin]
    for controller in pair:
        with pytest.raises(cls) as info:
            controller.evaluate(**point)
        err = info.value
        assert err.name == margin and err.condition == LAYOUT.margins[k].condition
        assert err.condition in str(err) and "fails by" in str(err)
        assert errors.margin_fails(err.margin, err.strict)
        out = controller.batch(**{n: np.array([point[n], POINT[n]]) for n in CALL})
        assert out.status.tolist() == [errors.DOMAIN_STATUS_BASE + k, Status.OK]
        assert np.isnan(out.tau[0]).all() and np.isfinite(out.tau[1]).all()
        assert type(out.error(0)) is cls and out.message(1) == ""
        assert cls.__name__ in out.message(0)


def test_margin_message_says_by_how_much(ctrl):
    with pytest.raises(errors.OutsideTubeError, match=r"\|d\| < R fails by 0.5 .*= -0.5"):
        ctrl.evaluate(**_with("q", 1, 5.5))


@pytest.mark.parametrize("name", CALL)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nonfinite_input_names_the_entry(pair, name, bad):
    group = LAYOUT.input(name)
    for controller in pair:
        with pytest.raises(NonFiniteInputError) as info:
            controller.evaluate(**_with(name, group.size - 1, bad))
        assert (info.value.input, info.value.entry) == (name, group.entries[-1])
        assert f"{name}.{group.entries[-1]} = {bad!r}" in str(info.value)


def test_sample_period(pair):
    for controller in pair:
        with pytest.raises(SamplePeriodError, match="Ts = -0.01"):
            controller.step(**POINT, Ts=-0.01)
        with pytest.raises(NonFiniteInputError, match="Ts"):
            controller.step(**POINT, Ts=math.nan)
        out = controller.batch(**POINT, Ts=np.array([0.0, -1.0, 0.01]))
        assert out.status.tolist() == [Status.OK, Status.NEGATIVE_TS, Status.OK]


def test_overflow_raises_nonfinite_output(pair):
    point = _with("v", 0, 1e200)
    for controller in pair:
        with pytest.raises(NonFiniteOutputError, match="tau_raw1|tau1"):
            controller.evaluate(**point)
        assert controller.batch(**point).status.tolist() == [Status.NONFINITE_OUTPUT]


def test_bad_shapes_are_value_errors(ctrl):
    with pytest.raises(ValueError, match=r"q=.*4 numbers \(s, d, theta, beta\)"):
        ctrl.evaluate(**{**POINT, "q": (0.0, 1.0, 0.0)})
    with pytest.raises(ValueError, match="v=1.0"):
        ctrl.evaluate(**{**POINT, "v": 1.0})
    with pytest.raises(ValueError, match="real numbers"):
        ctrl.evaluate(**{**POINT, "v": ("a", 1.0)})
    with pytest.raises(ValueError, match=r"path: shape \(3, 3\)"):
        ctrl.batch(**{**POINT, "path": np.zeros((3, 3))})
    with pytest.raises(ValueError, match="rows"):
        ctrl.batch(**{**POINT, "q": np.zeros((3, 4)), "v": np.zeros((2, 2))})


def test_kernel_parameters_are_read_only(ctrl):
    k = ctrl.kernel()
    np.testing.assert_array_equal(k.p, PAPER.to_vector())
    with pytest.raises(ValueError):
        k.p[0] = 2.0
    with pytest.raises(AttributeError):
        k.q = np.zeros(4)


def test_batch_raise_for_status_reports_the_point(ctrl):
    pts = {n: np.array([POINT[n]] * 3) for n in CALL}
    pts["q"][2, 1] = 6.0
    out = ctrl.batch(**pts)
    np.testing.assert_array_equal(out.column("tau1"), out.tau[:, 0])
    with pytest.raises(errors.OutsideTubeError, match="^point 2 "):
        out.raise_for_status()


# -- hypothesis: never a non-finite output without an error -----------------------------

_SPECIAL = [0.0, -0.0, 1.0, -1.0, math.pi / 2, -math.pi / 2, 5.0, -5.0, 0.1, 0.2, 1 / 1.4,
            1.25, 1 / 0.6, 5.0, 1e-300, 1e300, -1e300, 1.7976931348623157e308, math.nan,
            math.inf, -math.inf]
_number = st.one_of(st.sampled_from(_SPECIAL),
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(-10, 10))


# Ranges inside the domain of PAPER (R = 5, |curv| < 0.19 so 1 - curv*d > 0.05).
_INSIDE = {"q": [(-100, 100), (-4.99, 4.99), (-1.57, 1.57), (-1.57, 1.57)],
           "v": [(-10, 10), (-10, 10)],
           "est": [(1 / 1.4, 1.25), (1 / 0.6, 5.0), (0.0, 0.0), (0.0, 0.0)],
           "ref": [(0.1, 10), (-10, 10)], "path": [(-0.19, 0.19), (-1, 1), (-1, 1), (-1, 1)],
           "Ts": [(0.0, 1.0)]}
_ENTRIES = [(name, i) for name, ranges in _INSIDE.items() for i in range(len(ranges))]


@st.composite
def _points(draw):
    """A point inside the domain with 0-3 entries replaced by arbitrary floats."""
    point = {name: [draw(st.floats(lo, hi)) for lo, hi in ranges]
             for name, ranges in _INSIDE.items()}
    for name, i in draw(st.lists(st.sampled_from(_ENTRIES), max_size=3)):
        point[name][i] = draw(_number)
    point["Ts"] = point["Ts"][0]
    return point


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(point=_points())
def test_never_nonfinite_output_without_error(ctrl, point):
    k = ctrl.kernel()
    for name in (*CALL, "Ts"):
        getattr(k, name)[:] = point[name]
    status = k()
    event(errors.status_names().get(status, str(status)))
    outputs = np.concatenate([k.tau, k.est_dot, k.est_next, k.diag])
    if status == Status.OK:
        assert np.isfinite(outputs).all()
        out = ctrl.step(**point)
        assert np.isfinite(np.array(out)).all()
        (b_l, b_u), (c_l, c_u) = PAPER.estimate_bounds
        assert b_l <= out.bhat_next <= b_u and c_l <= out.chat_next <= c_u
    else:
        assert isinstance(k.error(), errors.ControllerError)
        with pytest.raises(errors.ControllerError):
            ctrl.step(**point)
    batch = ctrl.batch(**{n: np.array([point[n]]) for n in CALL}, Ts=point["Ts"])
    assert batch.status.tolist() == [status]
    fallback = _fallback_kernel()
    for name in (*CALL, "Ts"):
        getattr(fallback, name)[:] = point[name]
    assert fallback() == status


_FALLBACK = {}


def _fallback_kernel():
    if "k" not in _FALLBACK:
        _FALLBACK["k"] = Controller(PAPER, backend=Backend.CASADI).kernel()
    return _FALLBACK["k"]
