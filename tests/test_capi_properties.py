"""The C API of the embedded bundle under any input: hypothesis through ctypes.

A host shared build of the exported bundle (``nhtrack.c`` and the generated
controller C, double and float) is called with inputs inside the domain, exactly on
and one ulp either side of each of its boundaries (|d| = R, |theta| = pi/2,
|beta| = pi/2, 1 - curv d = 0, v1* = eps_v, estimates at their bounds), and
with NaN, inf, huge and subnormal values anywhere. The contract of ``nhtrack.h``:

- ``NHTRACK_OK``: every output finite, the next estimates inside
  [1/l_max, 1/l_min] x [1/r_max, 1/r_min], and (step) stored in the state;
- otherwise the status of the first failed check (pointers, parameters, Ts,
  finiteness, the first failing domain margin, a non-finite output), the state
  unchanged and the safe output: zero torques, rates and diagnostics, next
  estimates = the state, margins as evaluated for domain errors and
  ``NHTRACK_ERR_NONFINITE_OUTPUT``, zero otherwise.

The expected margins are recomputed here from the manifest's conditions in the
build's precision (the same IEEE operations, so they agree bit for bit).
Parameter validation is enumerated field by field: every invalid value gets
``NHTRACK_ERR_INVALID_PARAMS`` and a message naming the field.
"""

from __future__ import annotations

import ctypes
import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

from runtime.export import PARAMS_SPEC, export, read_params_spec

REPO = Path(__file__).resolve().parents[1]
MANIFEST = json.loads((REPO / "generated" / "manifest.json").read_text())
MARGINS = MANIFEST["domain_margins"]
STRICT = [m["strict"] for m in MARGINS]
ESTIMATE_MARGINS = {i for i, m in enumerate(MARGINS)
                    if m["name"].startswith(("bhat_", "chat_", "what1_", "what2_"))}

# Status codes of nhtrack.h (domain codes: 1 + margin index).
OK, NONFINITE_INPUT, INVALID_PARAMS, INVALID_TS, NONFINITE_OUTPUT, NULL_POINTER = (
    0, 12, 13, 14, 15, 16)

# The structs of nhtrack.h, field by field (checked against offsetof in the fixture).
MEAS = ("s", "d", "theta", "beta", "v1", "v2")
REF = ("v1", "v1_dot")
PATH = ("curv", "curv_1", "curv_2", "curv_3")
PARAMS = tuple(MANIFEST["params"])
STATE = ("bhat", "chat", "what1", "what2")
DIAG = tuple(MANIFEST["diag"])
OUT = ("tau1", "tau2", "bhat_dot", "chat_dot", "what1_dot", "what2_dot", "bhat_next",
       "chat_next", "what1_next", "what2_next")

# The paper's Section V parameters (bundle example, embedded/main.c).
# Per-field rules and the paper's values: embedded/params.def (as nhtrack_params.h).
SPEC = read_params_spec(PARAMS_SPEC.read_text())
PAPER = {name: SPEC[name]["paper"] for name in PARAMS}
POINT = dict(meas=(0.0, 1.0, -0.7328, -0.041, 0.5, 0.1), ref=(3.0, 0.0),
             path=(0.2, 0.0, 0.0, 0.0), state=(0.91, 2.0, 0.0, 0.0))
# The offset estimates' box open (the paper's preset has w_max = 0: the box is the point 0),
# for the boundaries of the what margins.
OFFSET = dict(gamma_w1=50.0, gamma_w2=5.0, w_max1=2.0, w_max2=0.5)

HAVE_CC = shutil.which("cc") is not None


class _Plain:
    """Attribute access by the names application code writes: ``nhtrack_step`` ->
    the symbol ``nhtrack_step_f64``; other symbols as they are."""

    def __init__(self, lib: ctypes.CDLL, suffix: str):
        self._lib, self._suffix = lib, suffix

    def __getattr__(self, name: str):
        if name.startswith("nhtrack_"):
            fn = getattr(self._lib, name + self._suffix)
        else:
            fn = getattr(self._lib, name)
        setattr(self, name, fn)
        return fn


class CApi:
    """ctypes view of one host build (double or float) of the bundle's C API."""

    def __init__(self, lib_path: Path, prec: str):
        self.prec = prec
        self.np_real = np.float64 if prec == "f64" else np.float32
        real = ctypes.c_double if prec == "f64" else ctypes.c_float
        self.c_real = real

        def struct(name, fields, extra=()):
            return type(name, (ctypes.Structure,),
                        {"_fields_": [(f, real) for f in fields] + list(extra)})

        self.Meas, self.Ref, self.Path = (struct("Meas", MEAS), struct("Ref", REF),
                                          struct("Path", PATH))
        self.Params, self.State, self.Diag = (struct("Params", PARAMS), struct("State", STATE),
                                              struct("Diag", DIAG))
        self.Out = struct("Out", OUT, [("diag", self.Diag), ("margin", real * len(MARGINS)),
                                       ("flags", ctypes.c_uint)])
        self.Config = type("Config", (ctypes.Structure,), {"_fields_": [
            ("p", real * len(PARAMS)), ("b_l", real), ("b_u", real), ("c_l", real),
            ("c_u", real), ("valid", ctypes.c_ulong)]})
        # The public functions have precision-specific symbols (nhtrack.h); bind the
        # plain names to them.
        raw = ctypes.CDLL(str(lib_path))
        lib = self.lib = _Plain(raw, "_" + prec)
        P = ctypes.POINTER
        lib.nhtrack_step.argtypes = [P(self.State), P(self.Params), P(self.Meas), P(self.Ref),
                                     P(self.Path), real, P(self.Out)]
        lib.nhtrack_evaluate.argtypes = [P(self.State), P(self.Params), P(self.Meas),
                                         P(self.Ref), P(self.Path), P(self.Out)]
        lib.nhtrack_validate.argtypes = [P(self.Params), P(ctypes.c_char_p)]
        lib.nhtrack_init.argtypes = [P(self.State), P(self.Params)]
        lib.nhtrack_status_string.argtypes = [ctypes.c_int]
        lib.nhtrack_status_string.restype = ctypes.c_char_p
        lib.nhtrack_margin_is_strict.argtypes = [ctypes.c_int]
        C = P(self.Config)
        lib.nhtrack_configure.argtypes = [C, P(self.Params), P(ctypes.c_char_p)]
        lib.nhtrack_retune.argtypes = [C, P(self.State), P(self.Params), P(ctypes.c_char_p)]
        lib.nhtrack_reset.argtypes = [P(self.State), C]
        lib.nhtrack_step_validated.argtypes = [P(self.State), C, P(self.Meas), P(self.Ref),
                                               P(self.Path), real, P(self.Out)]
        lib.nhtrack_evaluate_validated.argtypes = [P(self.State), C, P(self.Meas), P(self.Ref),
                                                   P(self.Path), P(self.Out)]
        for fn in ("nhtrack_step", "nhtrack_evaluate", "nhtrack_validate", "nhtrack_init",
                   "nhtrack_margin_is_strict", "nhtrack_configure", "nhtrack_retune",
                   "nhtrack_reset", "nhtrack_step_validated", "nhtrack_evaluate_validated"):
            getattr(lib, fn).restype = ctypes.c_int

    def r(self, x: float):
        """x rounded to the build's precision (numpy scalar: arithmetic stays in it)."""
        with np.errstate(over="ignore"):
            return self.np_real(x)

    def params(self, **change) -> ctypes.Structure:
        return self.Params(**{**PAPER, **change})

    def validate(self, prm) -> tuple[int, str | None]:
        why = ctypes.c_char_p(b"unset")
        st_ = self.lib.nhtrack_validate(ctypes.byref(prm), ctypes.byref(why))
        return st_, None if why.value is None else why.value.decode()

    def status_string(self, status: int) -> str:
        return self.lib.nhtrack_status_string(status).decode()


# ------------------------------------------------------------------ the build

LAYOUT_C = """
#include <stddef.h>
#include "nhtrack.h"
#define T(type, ...) const size_t nht_layout_##type[] = {sizeof(nhtrack_##type), __VA_ARGS__};
"""


def _layout_source() -> str:
    """C exporting sizeof and every offsetof of the mirrored structs."""
    src = [LAYOUT_C]
    for cname, fields in (("measurement", MEAS), ("reference", REF), ("path_sample", PATH),
                          ("params", PARAMS), ("state", STATE), ("diagnostics", DIAG),
                          ("output", (*OUT, "diag", "margin", "flags")),
                          ("config", ("p", "b_l", "b_u", "c_l", "c_u", "valid"))):
        src.append(f"T({cname}, " + ", ".join(f"offsetof(nhtrack_{cname}, {f})"
                                               for f in fields) + ")")
    return "\n".join(src) + "\n"


def _check_layout(api: CApi) -> None:
    for cname, cls in (("measurement", api.Meas), ("reference", api.Ref),
                       ("path_sample", api.Path), ("params", api.Params),
                       ("state", api.State), ("diagnostics", api.Diag), ("output", api.Out),
                       ("config", api.Config)):
        names = [f for f, _ in cls._fields_]
        got = list((ctypes.c_size_t * (1 + len(names))).in_dll(api.lib._lib,
                                                               f"nht_layout_{cname}"))
        want = [ctypes.sizeof(cls)] + [getattr(cls, f).offset for f in names]
        assert got == want, (f"ctypes mirror of nhtrack_{cname} differs from nhtrack.h "
                             f"(sizeof, offsets: C {got}, here {want}): update this test")


@pytest.fixture(scope="module")
def bundle(tmp_path_factory) -> Path:
    return export(tmp_path_factory.mktemp("capi") / "bundle", measure=False)


@pytest.fixture(scope="module", params=["f64", "f32"])
def api(request, bundle) -> CApi:
    if not HAVE_CC:
        pytest.skip("needs a host C compiler (cc): apt-get install build-essential")
    prec = request.param
    (bundle / "layout_check.c").write_text(_layout_source())
    defs, ctrl = ([], "nhtrack_controller.c") if prec == "f64" else (
        ["-DNHTRACK_SINGLE_PRECISION"], "nhtrack_controller_f32.c")
    lib = bundle / f"libnhtrack_{prec}.so"
    # The bundle's host flags (-ffp-contract=off: the margins recomputed here round alike).
    subprocess.run(["cc", "-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared", *defs,
                    f"-I{bundle}", str(bundle / "nhtrack.c"), str(bundle / ctrl),
                    str(bundle / "layout_check.c"), "-lm", "-o", str(lib)],
                   check=True, capture_output=True, text=True)
    capi = CApi(lib, prec)
    _check_layout(capi)
    return capi


# ------------------------------------------------------------------ the contract


def expected_margins(api: CApi, prm, meas, ref, path, est) -> np.ndarray:
    """The manifest's domain conditions as margins, in the build's precision."""
    r = api.r
    one, half_pi = r(1.0), r(1.5707963267948966)
    with np.errstate(all="ignore"):
        m = [r(prm.R) - abs(r(meas.d)), half_pi - abs(r(meas.theta)),
             half_pi - abs(r(meas.beta)), one - r(meas.d) * r(path.curv),
             r(ref.v1) - r(prm.eps_v), r(est.bhat) - one / r(prm.l_max),
             one / r(prm.l_min) - r(est.bhat), r(est.chat) - one / r(prm.r_max),
             one / r(prm.r_min) - r(est.chat), r(prm.w_max1) - abs(r(est.what1)),
             r(prm.w_max2) - abs(r(est.what2))]
    return np.array(m, dtype=api.np_real)


def _holds(margin: float, strict: bool) -> bool:
    return margin > 0 if strict else margin >= 0


def _reals(struct) -> list[float]:
    return [getattr(struct, f) for f, _ in struct._fields_]


def _bits(api: CApi, values) -> bytes:
    return np.asarray(values, dtype=api.np_real).tobytes()


def call(api: CApi, kind: str, prm, meas, ref, path, state, Ts: float = 0.0):
    """One nhtrack_step / nhtrack_evaluate on fresh structs, its contract checked.

    Returns (status, output); asserts the status nhtrack.h documents for the input.
    """
    st_in = api.State(*state)
    before = bytes(st_in)
    out = api.Out()
    ctypes.memmove(ctypes.byref(out), b"\x5a" * ctypes.sizeof(out), ctypes.sizeof(out))
    if kind == "step":
        status = api.lib.nhtrack_step(st_in, prm, meas, ref, path, Ts, out)
    else:
        status = api.lib.nhtrack_evaluate(st_in, prm, meas, ref, path, out)
    enforce = kind == "step"
    ts = api.c_real(Ts).value
    est = api.State.from_buffer_copy(before)
    inputs = [*_reals(meas), *_reals(ref), *_reals(path), *_reals(est)]
    margins = expected_margins(api, prm, meas, ref, path, est)
    failing = [i for i in range(len(MARGINS)) if not _holds(margins[i], STRICT[i])
               and (enforce or i not in ESTIMATE_MARGINS)]
    text = api.status_string(status)
    if currently_in_test_context():
        event(f"{api.prec} {kind}: {text}")

    if kind == "step" and not (math.isfinite(ts) and ts >= 0):
        want = {INVALID_TS}
    elif not all(math.isfinite(x) for x in inputs):
        want = {NONFINITE_INPUT}
    elif failing:
        want = {1 + failing[0]}
    else:
        want = {OK, NONFINITE_OUTPUT}
    assert status in want, f"status {status} ({text}), expected {want}"

    outputs = [*(getattr(out, f) for f in OUT), *_reals(out.diag)]
    if status == OK:
        assert all(math.isfinite(x) for x in [*outputs, *out.margin]), outputs
        r = api.r
        b_l, b_u = r(1.0) / r(prm.l_max), r(1.0) / r(prm.l_min)
        c_l, c_u = r(1.0) / r(prm.r_max), r(1.0) / r(prm.r_min)
        assert b_l <= out.bhat_next <= b_u and c_l <= out.chat_next <= c_u
        assert abs(out.what1_next) <= prm.w_max1 and abs(out.what2_next) <= prm.w_max2
        if kind == "step":
            assert (st_in.bhat, st_in.chat, st_in.what1, st_in.what2) == (
                out.bhat_next, out.chat_next, out.what1_next, out.what2_next)
        else:
            assert bytes(st_in) == before
        d = out.diag
        assert out.flags == (1 * (d.limited1 != 0) | 2 * (d.limited2 != 0)
                             | 4 * (d.implausible != 0))
        assert abs(out.tau1) <= prm.tau_max1 and abs(out.tau2) <= prm.tau_max2
        if out.flags & 3:  # a limited channel holds the update laws
            assert (out.bhat_dot, out.chat_dot, out.what1_dot, out.what2_dot) == (0, 0, 0, 0)
    else:
        assert out.flags == 0
        assert bytes(st_in) == before, "state changed by a failed call"
        assert [getattr(out, f) for f in OUT[:6]] == [0] * 6
        assert all(x == 0 for x in _reals(out.diag))
        assert _bits(api, [out.bhat_next, out.chat_next, out.what1_next,
                           out.what2_next]) == before, "next != unchanged state"
    if status == OK or 1 <= status <= len(MARGINS) or status == NONFINITE_OUTPUT:
        assert _bits(api, list(out.margin)) == margins.tobytes(), (list(out.margin), margins)
    else:
        assert list(out.margin) == [0.0] * len(MARGINS)
    return status, out


# ------------------------------------------------------------------ strategies

_SPECIAL = [math.nan, -math.nan, math.inf, -math.inf, 0.0, -0.0, 1e300, -1e300,
            1.7976931348623157e308, -1.7976931348623157e308, 5e-324, -5e-324,
            2.2250738585072014e-308, 1e30, -1e30, 3.4028235e38, 1e-45, math.pi / 2]
_wild = st.one_of(st.sampled_from(_SPECIAL), st.floats(allow_nan=True, allow_infinity=True))

# Inside the domain of PAPER: R = 5, |curv| <= 0.19 so 1 - curv d >= 0.05.
_INSIDE = {"meas": [(-100, 100), (-4.99, 4.99), (-1.57, 1.57), (-1.57, 1.57), (-10, 10),
                    (-10, 10)],
           "ref": [(0.1, 10), (-10, 10)], "path": [(-0.19, 0.19), (-1, 1), (-1, 1), (-1, 1)],
           "state": [(1 / 1.4, 1.25), (1 / 0.6, 5.0), (0.0, 0.0), (0.0, 0.0)]}
_ENTRIES = [(g, i) for g, ranges in _INSIDE.items() for i in range(len(ranges))]


@st.composite
def inside(draw) -> dict[str, list[float]]:
    return {g: [draw(st.floats(lo, hi)) for lo, hi in ranges] for g, ranges in _INSIDE.items()}


def _ulp_moves(api: CApi, x, n: int):
    """x moved by n ulps in the build's precision."""
    x = api.r(x)
    for _ in range(abs(n)):
        x = np.nextafter(x, api.r(math.copysign(math.inf, n)), dtype=api.np_real)
    return x


# The boundary of each domain condition, in manifest order.
BOUNDARY_KINDS = ["d", "theta", "beta", "curv", "v1_ref", "bhat_low", "bhat_high",
                  "chat_low", "chat_high", "what1", "what2"]


def on_boundary(api: CApi, case: dict, kind: str, sign: float, ulps: int, k: int = 1) -> dict:
    """``case`` with the condition ``kind`` at its boundary, moved by ``ulps`` (inwards > 0).

    For ``1 - curv d = 0``: d = sign 2^k, so that curv = 1/d is exact.
    """
    r, case = api.r, {g: list(v) for g, v in case.items()}
    p = PAPER
    if kind == "d":  # |d| = R
        case["path"][0] = 0.0
        case["meas"][1] = sign * _ulp_moves(api, p["R"], -ulps)
    elif kind in ("theta", "beta"):  # |.| = pi/2 (the generated constant)
        case["meas"][2 if kind == "theta" else 3] = sign * _ulp_moves(
            api, 1.5707963267948966, -ulps)
    elif kind == "curv":  # 1 - curv d = 0
        d = sign * 2.0 ** k
        case["meas"][1] = d
        case["path"][0] = math.copysign(float(_ulp_moves(api, 1 / abs(d), -ulps)), d)
    elif kind == "v1_ref":  # v1* = eps_v
        case["ref"][0] = _ulp_moves(api, p["eps_v"], ulps)
    elif kind in ("what1", "what2"):  # |what_i| = w_max_i (of OFFSET: see boundary_params)
        i = 2 if kind == "what1" else 3
        case["state"][i] = sign * _ulp_moves(api, OFFSET[f"w_max{i - 1}"], -ulps)
    else:
        which = {"bhat_low": (0, "l_max", 1), "bhat_high": (0, "l_min", -1),
                 "chat_low": (1, "r_max", 1), "chat_high": (1, "r_min", -1)}[kind]
        i, bound, inward = which
        case["state"][i] = _ulp_moves(api, r(1.0) / r(p[bound]), inward * ulps)
    return case


def boundary_params(api: CApi, kind: str):
    """The parameters of a boundary case: the preset, the offset box open for what."""
    return api.params(**OFFSET) if kind in ("what1", "what2") else None


def structs(api: CApi, case: dict, prm=None):
    return (prm or api.params(), api.Meas(*case["meas"]), api.Ref(*case["ref"]),
            api.Path(*case["path"]), case["state"])


# ------------------------------------------------------------------ properties

_settings = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_settings
@given(base=inside(), edits=st.lists(st.tuples(st.sampled_from(_ENTRIES), _wild), max_size=3),
       Ts=st.one_of(st.floats(0, 1), _wild), kind=st.sampled_from(["step", "evaluate"]))
def test_any_input_gives_ok_or_its_status(api, base, edits, Ts, kind):
    """Inside the domain with 0-3 entries replaced by NaN, inf, huge, subnormal values."""
    for (group, i), value in edits:
        base[group][i] = value
    call(api, kind, *structs(api, base), Ts=Ts)


@_settings
@given(base=inside(), kind=st.sampled_from(BOUNDARY_KINDS), sign=st.sampled_from([1.0, -1.0]),
       ulps=st.sampled_from([-1, 0, 1]), k=st.integers(-2, 2),
       call_kind=st.sampled_from(["step", "evaluate"]))
def test_domain_boundaries(api, base, kind, sign, ulps, k, call_kind):
    """Exactly on each boundary, one ulp outside (-1) and one ulp inside (+1)."""
    case = on_boundary(api, base, kind, sign, ulps, k)
    status, _ = call(api, call_kind, *structs(api, case, boundary_params(api, kind)), Ts=1e-3)
    index = BOUNDARY_KINDS.index(kind)
    outside = ulps < 0 or (ulps == 0 and STRICT[index])
    if outside and (call_kind == "step" or index not in ESTIMATE_MARGINS):
        assert status == 1 + index
    else:  # inside, on a non-strict boundary, or an estimate margin that evaluate reports
        assert status in (OK, NONFINITE_OUTPUT)  # NONFINITE_OUTPUT: tan next to pi/2


def test_boundaries_give_their_status_exactly(api):
    """The paper's point pushed onto each boundary, both builds: the documented status."""
    base = {"meas": list(POINT["meas"]), "ref": list(POINT["ref"]),
            "path": list(POINT["path"]), "state": list(POINT["state"])}
    for index, kind in enumerate(BOUNDARY_KINDS):
        prm = boundary_params(api, kind)
        on = call(api, "step", *structs(api, on_boundary(api, base, kind, 1.0, 0), prm),
                  Ts=1e-3)[0]
        out = call(api, "step", *structs(api, on_boundary(api, base, kind, 1.0, -1), prm),
                   Ts=1e-3)[0]
        assert out == 1 + index, kind
        assert on == (1 + index if STRICT[index] else OK), kind
    # Estimates exactly at all four bounds at once are valid.
    r = api.r
    for bhat, chat in ((1 / r(1.4), 1 / r(0.6)), (1 / r(0.8), 1 / r(0.2))):
        base["state"] = [bhat, chat, 0.0, 0.0]
        assert call(api, "step", *structs(api, base), Ts=1e3)[0] == OK


@settings(max_examples=60, deadline=None)
@given(steps=st.lists(st.tuples(inside(), st.one_of(st.floats(0, 100), _wild)), min_size=1,
                      max_size=20))
def test_repeated_steps_keep_the_estimates_in_their_intervals(api, steps):
    """The state fed forward: after any sequence of calls it is in the projection set."""
    state = api.State(*POINT["state"])
    prm = api.params()
    r = api.r
    for case, Ts in steps:
        before = bytes(state)
        out = api.Out()
        status = api.lib.nhtrack_step(state, prm, api.Meas(*case["meas"]), api.Ref(*case["ref"]),
                                      api.Path(*case["path"]), Ts, out)
        if status != OK:
            assert bytes(state) == before
        assert r(1.0) / r(1.4) <= state.bhat <= r(1.0) / r(0.8)
        assert r(1.0) / r(0.6) <= state.chat <= r(1.0) / r(0.2)


# ------------------------------------------------------------------ parameters

# Invalid values of every field (the paper's values elsewhere): NaN and +-inf for all,
# plus values that break each rule of nhtrack_validate in both precisions.
# Values that break each per-field rule of params.def, for every field.
_BREAK_RULE = {">0": [0.0, -0.0, -1.0, -1e-30], ">=0": [-1e-30, -1.0], "real": [],
               "[0,1]": [-0.1, 1.5, -1e-30], ">0|inf": [0.0, -1.0]}
RULE_BREAKERS = {
    "k2": [0.0, -1.0], "k3": [0.0, -0.0], "k4": [-1e-30],
    "kp11": [0.0, -1.0], "kp12": [1.0, -1.0, 1e200], "kp22": [0.0, -1.0],
    "gamma1": [0.0], "gamma2": [-1.0], "delta1": [-1e-30], "delta2": [-1e-30],
    "b0": [0.5, 1.3, 1 / 1.4 - 1e-6], "c0": [1.0, 5.5],
    "l_min": [0.0, -0.8, 1.5, 5e-324], "l_max": [0.7, -1.0],
    "r_min": [0.0, 0.7, 5e-324], "r_max": [0.1, 0.0],
    "R": [0.0, -5.0], "eps_v": [0.0, -0.1],
    "lambda_paper": [-0.1, 1.5, -1e-30], "m_max": [-1.0], "I_max": [-1e-30],
    "Is_max": [-0.1, 0.01], "g_slope_max": [-9.81],
    "m_min": [2.5], "Is_min": [0.2],  # > m_max, > Is_max
}
_NONFINITE = {f: [math.nan, -math.inf] + ([] if SPEC[f]["rule"] == ">0|inf" else [math.inf])
              for f in PARAMS}
INVALID = [(f, v) for f in PARAMS
           for v in dict.fromkeys([*_NONFINITE[f], *RULE_BREAKERS.get(f, []),
                                   *_BREAK_RULE[SPEC[f]["rule"]]])]


def test_every_parameter_field_is_enumerated():
    assert set(RULE_BREAKERS) <= set(PARAMS) and set(SPEC) == set(PARAMS)


@pytest.mark.parametrize(("field", "value"), INVALID, ids=[f"{f}={v!r}" for f, v in INVALID])
def test_each_invalid_field_is_named(api, field, value):
    prm = api.params(**{field: value})
    status, why = api.validate(prm)
    assert status == INVALID_PARAMS, (field, value, why)
    assert why is not None and re.search(rf"\b{re.escape(field)}\b", why), why
    assert api.lib.nhtrack_validate(prm, None) == INVALID_PARAMS
    state = api.State(*POINT["state"])
    assert api.lib.nhtrack_init(state, prm) == INVALID_PARAMS
    assert (state.bhat, state.chat) == (api.r(0.91), api.r(2.0))
    out = api.Out()
    assert api.lib.nhtrack_step(state, prm, api.Meas(*POINT["meas"]), api.Ref(*POINT["ref"]),
                                api.Path(*POINT["path"]), 1e-3, out) == INVALID_PARAMS
    assert (out.tau1, out.tau2, out.bhat_dot, out.chat_dot) == (0, 0, 0, 0)
    assert (out.bhat_next, out.chat_next) == (state.bhat, state.chat) == (api.r(0.91),
                                                                         api.r(2.0))
    assert list(out.margin) == [0.0] * len(MARGINS)


def test_subnormal_bounds_are_rejected(api):
    """The smallest subnormal of the build passes > 0, but its reciprocal is inf."""
    tiny = float(np.nextafter(api.r(0.0), api.r(1.0)))
    for field, c0 in (("l_min", 2.0), ("r_min", 3.0)):
        status, why = api.validate(api.params(**{field: tiny}, c0=c0))
        assert status == INVALID_PARAMS and why.startswith(f"{field} too small"), why


# Valid parameter sets on the edge of a rule, as functions of the precision `r`.
EDGES = {
    "l_min=l_max": lambda r: dict(l_min=1.4, b0=float(r(1.0) / r(1.4))),
    "r_min=r_max": lambda r: dict(r_max=0.2, c0=float(r(1.0) / r(0.2))),
    "b0=1/l_max": lambda r: dict(b0=float(r(1.0) / r(1.4))),
    "b0=1/l_min": lambda r: dict(b0=float(r(1.0) / r(0.8))),
    "c0=1/r_max": lambda r: dict(c0=float(r(1.0) / r(0.6))),
    "c0=1/r_min": lambda r: dict(c0=float(r(1.0) / r(0.2))),
    "lambda_paper=1": lambda r: dict(lambda_paper=1.0),
    "lambda_paper=0.5": lambda r: dict(lambda_paper=0.5),
    "bounds=0": lambda r: dict(m_max=0.5, I_max=0.0, Is_max=0.0, g_slope_max=0.0),
    "no limits": lambda r: dict(tau_max1=math.inf, tau_max2=math.inf, tau_plausible=math.inf),
    "tight limits": lambda r: dict(tau_max1=1e-3, tau_max2=1e-3, tau_plausible=1e-3),
    "paper's law": lambda r: dict(kappa_ts=0.0, k_b=0.0),
    "corrected law": lambda r: dict(kappa_ts=2.0, k_b=1.0),
    "offset-free law": lambda r: dict(kappa_ts=2.0, k_b=1.0, delta1=0.0, gamma_w1=5000.0,
                                      gamma_w2=5000.0, w_max1=2.0, w_max2=0.5),
    "kp12 near singular": lambda r: dict(kp12=0.999),
    "tiny gain": lambda r: dict(k2=1e-30, gamma1=1e-30, delta2=1e-30),
    "wide bounds": lambda r: dict(l_min=1e-30, l_max=1e30, b0=1.0, r_min=1e-30, r_max=1e30,
                                  c0=1.0),
}


@pytest.mark.parametrize("edge", list(EDGES))
def test_parameters_on_the_edge_of_validity(api, edge):
    """Closed intervals are closed: each set is valid and the law runs on it."""
    prm = api.params(**EDGES[edge](api.r))
    assert api.validate(prm) == (OK, None)
    state = api.State()
    assert api.lib.nhtrack_init(state, prm) == OK
    assert (state.bhat, state.chat) == (prm.b0, prm.c0)
    base = {"meas": list(POINT["meas"]), "ref": list(POINT["ref"]),
            "path": list(POINT["path"]), "state": [prm.b0, prm.c0]}
    call(api, "step", *structs(api, base, prm), Ts=1e-3)


def _valid_in_python(api: CApi, prm) -> bool:
    """The rules of nhtrack.h, in the build's precision."""
    r = api.r
    p = {f: r(getattr(prm, f)) for f in PARAMS}
    one = r(1.0)
    per_field = {">0": lambda x: np.isfinite(x) and x > 0,
                 ">=0": lambda x: np.isfinite(x) and x >= 0,
                 "real": lambda x: np.isfinite(x),
                 "[0,1]": lambda x: np.isfinite(x) and 0 <= x <= 1,
                 ">0|inf": lambda x: x > 0}
    with np.errstate(all="ignore"):
        return bool(
            all(per_field[SPEC[f]["rule"]](x) for f, x in p.items())
            and p["kp11"] > 0 and p["kp11"] * p["kp22"] - p["kp12"] * p["kp12"] > 0
            and 0 < p["l_min"] <= p["l_max"] and np.isfinite(one / p["l_min"])
            and 0 < p["r_min"] <= p["r_max"] and np.isfinite(one / p["r_min"])
            and one / p["l_max"] <= p["b0"] <= one / p["l_min"]
            and one / p["r_max"] <= p["c0"] <= one / p["r_min"]
            and p["m_min"] <= p["m_max"] and (not p["Is_max"] > 0 or p["Is_min"] <= p["Is_max"]))


@settings(max_examples=300, deadline=None)
@given(edits=st.lists(st.tuples(st.sampled_from(PARAMS),
                                st.one_of(_wild, st.floats(-2, 2), st.floats(0, 10))),
                      min_size=1, max_size=4))
def test_random_parameters_validate_as_documented(api, edits):
    prm = api.params(**dict(edits))
    status, why = api.validate(prm)
    valid = _valid_in_python(api, prm)
    event(f"{api.prec}: {'valid' if valid else 'invalid'}")
    assert status == (OK if valid else INVALID_PARAMS), why
    assert (why is None) == valid
    if valid:
        base = {"meas": list(POINT["meas"]), "ref": list(POINT["ref"]),
                "path": list(POINT["path"]), "state": [prm.b0, prm.c0]}
        call(api, "step", *structs(api, base, prm), Ts=1e-3)


# ------------------------------------------------------------------ pointers, strings

ARGS = ("state", "params", "meas", "ref", "path", "out")


@pytest.mark.parametrize("kind", ["step", "evaluate"])
@pytest.mark.parametrize("null", ARGS)
def test_null_pointer(api, kind, null):
    prm, meas, ref, path, est = structs(api, {g: POINT[g] for g in POINT})
    state, out = api.State(*est), api.Out()
    args = dict(state=state, params=prm, meas=meas, ref=ref, path=path, out=out)
    args[null] = None
    if kind == "step":
        status = api.lib.nhtrack_step(args["state"], args["params"], args["meas"], args["ref"],
                                      args["path"], 1e-3, args["out"])
    else:
        status = api.lib.nhtrack_evaluate(args["state"], args["params"], args["meas"],
                                          args["ref"], args["path"], args["out"])
    assert status == NULL_POINTER
    assert (state.bhat, state.chat) == (api.r(0.91), api.r(2.0))
    if null != "out":
        keep = (0.0,) * 4 if null == "state" else (state.bhat, state.chat, state.what1,
                                                   state.what2)
        assert (out.tau1, out.tau2, out.bhat_dot, out.chat_dot) == (0, 0, 0, 0)
        assert (out.what1_dot, out.what2_dot) == (0, 0)
        assert (out.bhat_next, out.chat_next, out.what1_next, out.what2_next) == keep
        assert list(out.margin) == [0.0] * len(MARGINS)


def test_null_params_and_state(api):
    why = ctypes.c_char_p(b"unset")
    assert api.lib.nhtrack_validate(None, ctypes.byref(why)) == NULL_POINTER
    assert why.value == b"params is NULL"
    assert api.lib.nhtrack_validate(None, None) == NULL_POINTER
    assert api.lib.nhtrack_init(None, api.params()) == NULL_POINTER
    state = api.State(1.0, 3.0)
    assert api.lib.nhtrack_init(state, None) == NULL_POINTER
    assert (state.bhat, state.chat) == (1.0, 3.0)


def test_status_strings_and_margin_strictness(api):
    texts = [api.status_string(s) for s in range(NULL_POINTER + 1)]
    assert all(texts) and len(set(texts)) == len(texts) and "unknown status" not in texts
    for i, m in enumerate(MARGINS):
        assert texts[1 + i] == f"{m['condition']} violated"
        assert api.lib.nhtrack_margin_is_strict(i) == int(m["strict"])
    for bad in (-1, NULL_POINTER + 1, 2**31 - 1, -(2**31)):
        assert api.status_string(bad) == "unknown status"
    for bad in (-1, len(MARGINS), 2**31 - 1):
        assert api.lib.nhtrack_margin_is_strict(bad) == -1


# ------------------------------------------------------------------ validated handle, re-tuning


def _cfg_fields(cfg) -> tuple:
    """A handle's contents without its padding bytes."""
    return (bytes(cfg.p), cfg.b_l, cfg.b_u, cfg.c_l, cfg.c_u, cfg.valid)


def _configured(api: CApi, prm) -> ctypes.Structure:
    cfg = api.Config()
    why = ctypes.c_char_p(b"unset")
    assert api.lib.nhtrack_configure(cfg, prm, ctypes.byref(why)) == OK, why.value
    assert why.value is None
    return cfg


@settings(max_examples=200, deadline=None)
@given(base=inside(), edits=st.lists(st.tuples(st.sampled_from(_ENTRIES), _wild), max_size=2),
       Ts=st.one_of(st.floats(0, 1), _wild))
def test_validated_step_is_the_checked_step(api, base, edits, Ts):
    """Same status, outputs and state, byte for byte, with the handle validated once."""
    for (group, i), value in edits:
        base[group][i] = value
    prm, meas, ref, path, state = structs(api, base)
    cfg = _configured(api, prm)
    s1, s2 = api.State(*state), api.State(*state)
    o1, o2 = api.Out(), api.Out()
    st1 = api.lib.nhtrack_step(s1, prm, meas, ref, path, Ts, o1)
    st2 = api.lib.nhtrack_step_validated(s2, cfg, meas, ref, path, Ts, o2)
    assert st1 == st2 and bytes(o1) == bytes(o2) and bytes(s1) == bytes(s2)
    st1 = api.lib.nhtrack_evaluate(s1, prm, meas, ref, path, o1)
    st2 = api.lib.nhtrack_evaluate_validated(s2, cfg, meas, ref, path, o2)
    assert st1 == st2 and bytes(o1) == bytes(o2)


@st.composite
def bounds(draw):
    """Valid wheelbase and radius bounds with leakage centres inside their intervals."""
    l_min = draw(st.floats(0.3, 2.0))
    l_max = draw(st.floats(l_min, 3.0))
    r_min = draw(st.floats(0.1, 0.7))
    r_max = draw(st.floats(r_min, 1.0))
    return dict(l_min=l_min, l_max=l_max, r_min=r_min, r_max=r_max,
                b0=2 / (l_min + l_max), c0=2 / (r_min + r_max))


@settings(max_examples=300, deadline=None)
@given(new=bounds(), bhat=st.floats(0.2, 4.0), chat=st.floats(0.5, 11.0))
def test_retune_projects_the_estimates(api, new, bhat, chat):
    """New bounds that exclude the estimates do not latch: the estimates are projected."""
    r = api.r
    prm = api.params(**new)
    if api.validate(prm)[0] != OK:  # b0, c0 rounded out of a float interval: skip
        return
    cfg = _configured(api, api.params())
    state = api.State(bhat, chat)
    b = (r(bhat), r(chat))
    assert api.lib.nhtrack_retune(cfg, state, prm, None) == OK
    b_l, b_u = r(1.0) / r(prm.l_max), r(1.0) / r(prm.l_min)
    c_l, c_u = r(1.0) / r(prm.r_max), r(1.0) / r(prm.r_min)
    assert state.bhat == min(max(b[0], b_l), b_u) and state.chat == min(max(b[1], c_l), c_u)
    assert _cfg_fields(cfg) == _cfg_fields(_configured(api, prm))
    # The controller runs on: no estimate-interval error after the projection.
    out = api.Out()
    status = api.lib.nhtrack_step_validated(state, cfg, api.Meas(*POINT["meas"]),
                                            api.Ref(*POINT["ref"]), api.Path(*POINT["path"]),
                                            1e-3, out)
    assert status in (OK, NONFINITE_OUTPUT) and not 6 <= status <= len(MARGINS)


@pytest.mark.parametrize(("field", "value"), INVALID[:40], ids=[f"{f}={v!r}"
                                                               for f, v in INVALID[:40]])
def test_retune_is_all_or_nothing(api, field, value):
    cfg = _configured(api, api.params())
    before_cfg = _cfg_fields(cfg)
    state = api.State(*POINT["state"])
    before = bytes(state)
    why = ctypes.c_char_p(b"unset")
    assert api.lib.nhtrack_retune(cfg, state, api.params(**{field: value}),
                                  ctypes.byref(why)) == INVALID_PARAMS
    assert _cfg_fields(cfg) == before_cfg and bytes(state) == before
    assert why.value is not None and field in why.value.decode()


def test_unconfigured_handle_is_rejected(api):
    cfg, state, out = api.Config(), api.State(*POINT["state"]), api.Out()
    assert api.lib.nhtrack_step_validated(state, cfg, api.Meas(*POINT["meas"]),
                                          api.Ref(*POINT["ref"]), api.Path(*POINT["path"]),
                                          1e-3, out) == INVALID_PARAMS
    assert (out.tau1, out.tau2) == (0, 0)
    assert api.lib.nhtrack_reset(state, cfg) == INVALID_PARAMS


# ------------------------------------------------------------------ torque limits, C and Python


def _python_params(prm_fields: dict):
    """runtime ControllerParams with the C parameter set's values."""
    import dataclasses

    from runtime.control import ControllerParams

    f = dict(prm_fields)
    kp = ((f.pop("kp11"), f.pop("kp12")), (None, f.pop("kp22")))
    kp = ((kp[0][0], kp[0][1]), (kp[0][1], kp[1][1]))
    f.pop("lambda_paper")
    tau_max = (f.pop("tau_max1"), f.pop("tau_max2"))
    pairs = {name: (f.pop(f"{name}1"), f.pop(f"{name}2")) for name in ("gamma_w", "w_max")}
    base = ControllerParams.paper()
    return dataclasses.replace(base, Kp=kp, tau_max=tau_max, **pairs, **f)


@settings(max_examples=150, deadline=None)
@given(base=inside(), limits=st.tuples(st.floats(0.1, 50), st.floats(0.1, 50)),
       plausible=st.floats(0.5, 100), Ts=st.sampled_from([0.0, 1e-3, 1e-2]))
def test_torque_limit_same_semantics_in_c_and_python(api, base, limits, plausible, Ts):
    """One generated law: the C API and the Python runtime limit, flag and hold alike.

    The Python runtime compiles the same generated C; in double precision the two
    agree bit for bit (torques, update-law rates, next estimates, the flags)."""
    if api.prec != "f64":
        return
    fields = {**PAPER, "tau_max1": limits[0], "tau_max2": limits[1], "tau_plausible": plausible}
    prm = api.params(**fields)
    assert api.validate(prm)[0] == OK
    ctrl = _controller_for(tuple(sorted(fields.items())))
    meas, ref, path, est = base["meas"], base["ref"], base["path"], base["state"]
    state, out = api.State(*est), api.Out()
    status = api.lib.nhtrack_step(state, prm, api.Meas(*meas), api.Ref(*ref), api.Path(*path),
                                  Ts, out)
    try:
        py = ctrl.step(q=meas[:4], v=meas[4:], est=est, ref=ref, path=path, Ts=Ts)
    except Exception:  # noqa: BLE001 - any controller error: the C call failed too
        event("controller error")
        assert status != OK
        return
    assert status == OK
    event(f"flags {out.flags}")
    assert (out.tau1, out.tau2) == tuple(py.tau)
    assert (out.bhat_dot, out.chat_dot, out.what1_dot, out.what2_dot) == tuple(py.est_dot)
    assert (out.bhat_next, out.chat_next, out.what1_next, out.what2_next) == tuple(py.est_next)
    d = py.diag
    assert out.flags == (1 * (d["limited1"] != 0) | 2 * (d["limited2"] != 0)
                         | 4 * (d["implausible"] != 0))
    assert abs(out.tau1) <= limits[0] and abs(out.tau2) <= limits[1]
    if out.flags & 3:
        assert tuple(py.est_dot) == (0.0,) * 4


_CONTROLLERS: dict = {}


def _controller_for(key: tuple):
    from runtime import Controller

    if key not in _CONTROLLERS:
        _CONTROLLERS.clear()
        _CONTROLLERS[key] = Controller(_python_params(dict(key)))
    return _CONTROLLERS[key]
