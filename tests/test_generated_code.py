"""Generated C (compiled here) against the SymPy expressions at seeded random points.

The SymPy side is evaluated with mpmath at 50 digits. The two pieces the C gets
from automatic differentiation (the bounds of |d alpha5/dt| and |d Psi11/dt|)
are checked against 50-digit numerical differentiation of the SymPy alpha5 along
q_dot at b = b_l and b = b_u.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from importlib.resources import files

import casadi as ca
import mpmath
import numpy as np
import pytest

from derive.backstepping import bhat, bhat_dot, v1r
from derive.checks import DPS, mp_function, random_points
from derive.config import (
    Is_min,
    Ts,
    car_bounds,
    delta2,
    gamma_w1,
    gamma_w2,
    k_b,
    kappa_ts,
    l_max,
    l_min,
    m_min,
    tau_max1,
    tau_max2,
    tau_plausible,
    v1,
    v2,
    w_max1,
    w_max2,
)
from derive.model import beta, curv_syms, d, s, theta
from derive.step4 import (
    chat,
    chat_rate_full,
    derive_torque_law,
    eta_dot_bound,
    psi_dot_bound,
    v1r_dot,
    what1,
    what2,
)

GEN = files("generated")
MANIFEST = json.loads(GEN.joinpath("manifest.json").read_text())
BOUNDS = car_bounds()
TOL = 1e-12


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler: install gcc to check the generated C")
    out = tmp_path_factory.mktemp("gen") / "ctrl.so"
    src = str(GEN.joinpath("nhtrack_controller.c"))
    subprocess.run([cc, "-O2", "-fPIC", "-shared", src, "-o", str(out), "-lm"], check=True)
    return ca.external(MANIFEST["controllers"]["tan"], str(out))


def _point_with_bounds(pt, rng):
    pt = dict(pt)
    for sym, val in zip(BOUNDS.params, (2.0, 2.0, 0.1, 0.3), strict=True):
        pt[sym] = val * rng.uniform(0.5, 1.5)
    pt[l_min] = min(pt[l_min], 1 / pt[bhat])  # keep bhat within [1/l_max, 1/l_min]
    pt[l_max] = max(pt[l_max], 1 / pt[bhat])
    return pt


def _inputs(pt):
    names = MANIFEST["params"]
    from derive.config import CONTROLLER_PARAMS

    table = {str(x): x for x in CONTROLLER_PARAMS + BOUNDS.params}
    return dict(
        q=[pt[s], pt[d], pt[theta], pt[beta]], v=[pt[v1], pt[v2]],
        est=[pt[bhat], pt[chat], pt[what1], pt[what2]],
        ref=[pt[v1r], pt[v1r_dot]], path=[pt[c] for c in curv_syms],
        p=[pt[table[n]] for n in names], Ts=pt[Ts],
    )


#: The Step 4 extensions away from their paper values: the sampled-data layer at
#: Ts = 5 ms (a small Is_min so that it is active), the R_b damping, torque limits
#: low enough to bind at some points (which then hold the update laws), the offset
#: compensation with its estimates inside the box (and the sampled gain cap at Ts).
EXTENDED = {kappa_ts: 2.0, Ts: 0.005, m_min: 0.3, Is_min: 0.002, k_b: 0.7,
            tau_max1: 3.0, tau_max2: 2.0, tau_plausible: 5.0, gamma_w1: 300.0,
            gamma_w2: 40.0, w_max1: 1.5, w_max2: 0.4, what1: 0.7, what2: -0.3}
DIAG_CHECKED = ("alpha5", "chi", "z4", "Pi", "Lambda1", "eta_dot_bound", "limited1",
                "limited2", "implausible", "delta2_eff1", "delta2_eff2", "damping_b")


@pytest.mark.parametrize("extensions", [{}, EXTENDED], ids=["paper", "extended"])
def test_generated_controller_matches_sympy(bs_tan, compiled, extensions):
    tl = derive_torque_law(bs_tan, BOUNDS)
    extra = BOUNDS.params
    fn = {k: mp_function(e, extra) for k, e in {
        "alpha5": bs_tan.alpha5, "bhat_dot": tl.bhat_dot, "chat_dot": tl.chat_dot,
        "bhat_dot_printed": tl.bhat_dot_printed,
        "tau1": tl.tau[0], "tau2": tl.tau[1], "chi": tl.chi, "z4": bs_tan.z4,
        "Pi": bs_tan.Pi, "Lambda1": tl.Lambda[0], "psi": tl.Psi11,
        "limited1": tl.limited[0], "limited2": tl.limited[1], "implausible": tl.implausible,
        "delta2_eff1": tl.delta2_eff[0], "delta2_eff2": tl.delta2_eff[1],
        "damping_b": tl.damping_b, "chat_rate_full": tl.chat_rate_full_expr,
        "what1_dot": tl.what_dot[0], "what2_dot": tl.what_dot[1],
    }.items()}
    diag = MANIFEST["diag"]
    rng = np.random.default_rng(12)
    worst = 0.0
    seen = {"limited": 0, "layer": 0}
    for pt in random_points(21, 8):
        pt = _point_with_bounds(pt, rng)
        pt.update(extensions)
        out = compiled(**_inputs(pt))
        with mpmath.workdps(DPS):
            # chi bounds d(alpha5)/dt along (10) as printed (the estimates move by its
            # sliding form, equal to it inside the bounds).
            bd = fn["bhat_dot"](pt)
            pt[bhat_dot] = fn["bhat_dot_printed"](pt)
            u1 = pt[v1] * mpmath.cos(pt[theta]) / (1 - pt[curv_syms[0]] * pt[d])

            def rate(f, b, pt=pt, u1=u1):
                # d f / dt along q_dot(b), bhat_dot, v1*_dot and curv_k' = curv_{k+1} s_dot
                kd = 1 - pt[curv_syms[0]] * pt[d]
                direction = {
                    d: u1 * kd * mpmath.tan(pt[theta]),
                    theta: -pt[curv_syms[0]] * u1
                    + b * u1 * kd * mpmath.tan(pt[beta]) / mpmath.cos(pt[theta]),
                    beta: pt[v2], bhat: pt[bhat_dot], v1r: pt[v1r_dot],
                    curv_syms[0]: pt[curv_syms[1]] * u1, curv_syms[1]: pt[curv_syms[2]] * u1,
                    curv_syms[2]: pt[curv_syms[3]] * u1,
                }

                def along(eps):
                    p2 = dict(pt)
                    for k, dv in direction.items():
                        p2[k] = mpmath.mpf(pt[k]) + eps * dv
                    return f(p2)

                return mpmath.diff(along, 0)

            ends = (1 / mpmath.mpf(pt[l_max]), 1 / mpmath.mpf(pt[l_min]))
            a5dot = max(abs(rate(fn["alpha5"], b)) for b in ends)
            pt[eta_dot_bound] = mpmath.sqrt(mpmath.mpf(pt[v1r_dot]) ** 2 + a5dot**2)
            pt[psi_dot_bound] = max(abs(rate(fn["psi"], b)) for b in ends)
            pt[chat_rate_full] = fn["chat_rate_full"](pt)  # the placeholder of (14)
            ref = {
                "tau1": fn["tau1"](pt), "tau2": fn["tau2"](pt), "bhat_dot": bd,
                "chat_dot": fn["chat_dot"](pt), "alpha5": fn["alpha5"](pt),
                "chi": fn["chi"](pt), "z4": fn["z4"](pt), "Pi": fn["Pi"](pt),
                "Lambda1": fn["Lambda1"](pt), "eta_dot_bound": pt[eta_dot_bound],
                **{k: fn[k](pt) for k in ("limited1", "limited2", "implausible",
                                          "delta2_eff1", "delta2_eff2", "damping_b",
                                          "what1_dot", "what2_dot")},
            }
        got = {
            "tau1": out["tau"][0], "tau2": out["tau"][1], "bhat_dot": out["est_dot"][0],
            "chat_dot": out["est_dot"][1], "what1_dot": out["est_dot"][2],
            "what2_dot": out["est_dot"][3],
            **{k: out["diag"][diag.index(k)] for k in DIAG_CHECKED},
        }
        seen["limited"] += int(float(ref["limited1"]) + float(ref["limited2"]) > 0)
        seen["layer"] += int(float(ref["delta2_eff2"]) > pt[delta2] * (1 + 1e-9))
        for k, r in ref.items():
            err = abs(float(got[k]) - float(r)) / max(1.0, abs(float(r)))
            worst = max(worst, err)
            assert err <= TOL, f"{k}: C {float(got[k])!r} vs SymPy {float(r)!r} ({err:.2e})"
    assert worst < TOL
    if extensions:
        # The extended case must exercise the limit (and hold) and the layer somewhere.
        assert seen["limited"] > 0 and seen["layer"] > 0, seen


def test_serialized_functions_match_c(compiled):
    ser = json.loads(GEN.joinpath("functions.casadi.json").read_text())["functions"]
    F = ca.Function.deserialize(ser[MANIFEST["controllers"]["tan"]])
    rng = np.random.default_rng(3)
    for pt in random_points(5, 5):
        args = _inputs(_point_with_bounds(pt, rng))
        a, b = compiled(**args), F(**args)
        for k in ("tau", "est_dot", "est_next", "diag"):
            np.testing.assert_allclose(np.array(a[k]), np.array(b[k]), rtol=1e-13, atol=1e-13)
