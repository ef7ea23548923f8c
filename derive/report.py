"""Write docs/derivation-report.md: what the derivation found, checked against the paper.

Run by ``make derive`` (``python -m derive --report docs/derivation-report.md``).
Deterministic: seeded points, numbers rounded to three significant digits.
"""

from __future__ import annotations

import json
from dataclasses import asdict

import sympy as sp

from derive.audit import AuditResult, lyapunov_audit
from derive.audit_search import SearchSettings, paper_law, run_audit
from derive.controller import ControllerBuild
from derive.crosscheck import Finding, dV4_identity, paper_crosscheck
from derive.model import substitute_curvature


def _latex(expr: sp.Expr) -> str:
    return sp.latex(sp.simplify(substitute_curvature(expr)))


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def audit_summary(res: AuditResult) -> dict:
    d = asdict(res)
    return {k: (float(_fmt(v)) if isinstance(v, float) else v) for k, v in d.items()}


#: The report runs the short seeded adversarial search (make audit runs the full one).
ADVERSARIAL_SETTINGS = SearchSettings.quick()
#: The worst state's entries the report prints.
ADV_STATE_KEYS = ("d", "theta", "beta", "u_tilde1", "u_tilde2", "v1_ref", "bhat", "chat",
                  "l", "r", "m", "I", "curv0", "p_k2", "p_k3", "p_delta2")


def _rounded(x):
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in x.items()}
    return float(_fmt(x)) if isinstance(x, float) else x


def adversarial_summary(build: ControllerBuild) -> list[dict]:
    """The short seeded adversarial search of the paper's law, rounded for the report."""
    res = run_audit(ADVERSARIAL_SETTINGS, laws=[paper_law()], build=build)["results"]
    keep = ("law", "lambda_form", "n_starts", "n_resolved", "n_violations", "worst_excess",
            "worst_family", "decomposition")
    out = []
    for e in res:
        d = {k: _rounded(e[k]) for k in keep}
        d["worst_state"] = {k: _rounded(e["worst_state"][k]) for k in ADV_STATE_KEYS}
        d["residuals_subtracted"] = _rounded({k: e["residuals_subtracted"][k] for k in (
            "n_starts", "n_violations", "worst_excess")})
        out.append(d)
    return out


def render(build: ControllerBuild, manifest: dict) -> str:
    bs, tl = build.backstepping, build.torque_law
    findings: list[Finding] = paper_crosscheck(bs, tl.Lambda_derived[0], tl.Lambda_paper[0])
    identity = dV4_identity(bs)
    audits = [lyapunov_audit(lambda_paper=lp, build=build) for lp in (0.0, 1.0)]
    control = lyapunov_audit(lambda_paper=0.0, build=build, drop_constant=True)
    L = bs.lie
    rows = "\n".join(
        f"| {f.name} | {f.printed_in} | {'yes' if f.agrees_for_random_gains else 'NO'} "
        f"({_fmt(f.max_rel_diff_random_gains)}) | "
        f"{'yes' if f.agrees_when_k2_equals_k3 else 'NO'} ({_fmt(f.max_rel_diff_k2_equals_k3)}) "
        f"| {f.difference} |" for f in findings)
    ops = "\n".join(f"| `{n}` | {f['n_instructions']} | {f['c_file']} |"
                    for n, f in sorted(manifest["functions"].items()))
    a_rows = "\n".join(
        f"| {a.lambda_form} | {a.n} | {a.violations} | {_fmt(a.max_excess)} | "
        f"{_fmt(a.max_residual_b)} | {_fmt(a.max_residual_lambda)} |" for a in audits)
    block = json.dumps([f.as_dict() for f in findings], indent=1, sort_keys=True)
    audit_block = json.dumps({"audits": [audit_summary(a) for a in audits],
                              "negative_control": audit_summary(control)},
                             indent=1, sort_keys=True)
    adv = adversarial_summary(build)
    adv_rows = "\n".join(
        f"| {e['lambda_form']} | {e['n_starts']} | {e['n_violations']} | "
        f"{_fmt(e['worst_excess'])} | {e['worst_family']} | {_fmt(e['decomposition']['R_b'])} | "
        f"{_fmt(e['decomposition']['R_lambda'])} | {_fmt(e['decomposition']['slack'])} | "
        f"{e['residuals_subtracted']['n_violations']} violations (worst "
        f"{_fmt(e['residuals_subtracted']['worst_excess'])}) |" for e in adv)
    adv_states = "\n".join(
        f"- {e['lambda_form']} Lambda_1: " + ", ".join(
            f"{k} = {_fmt(v)}" for k, v in e["worst_state"].items()) for e in adv)
    adv_block = json.dumps(adv, indent=1, sort_keys=True)
    adv_n = adv[0]["n_starts"]
    adv_families = ", ".join(ADVERSARIAL_SETTINGS.families)
    return f"""<!-- {manifest['_stamp']} -->
# Derivation report

Everything below is computed by `derive/` (`make derive` regenerates this file).
Comparisons are by value, with 50-digit arithmetic (mpmath) at seeded random
points inside the domain |d| < R, |theta|, |beta| < pi/2, 1 - curv d > 0, with
random gains **k2 != k3**, and again with k3 = k2. "Agrees" means a relative
difference below 1e-35.

## Derived small expressions

With z2 = h(d) = (2R/pi) tan(pi d / 2R) and curv_k the k-th derivative of curv(s):

- $L_{{g_1}} z_2 = {_latex(L["Lg1z2"])}$
- $L_{{g_3}} L_{{g_1}} z_2 = {_latex(L["Lg3Lg1z2"])}$
- $L_{{g_2}} L_{{g_3}} L_{{g_1}} z_2 = {_latex(L["Lg2Lg3Lg1z2"])}$
- $z_3 = {_latex(bs.z3)}$
- $\\alpha_4 = {_latex(bs.alpha4)}$

L_g2 L_g3 L_g1 z2 = h'(d) (1 - curv d)^2 sec^3(theta) sec^2(beta) has no zero in the
domain (h' >= 1), so alpha5 is well defined (tests/test_derive_structure.py).
Structural zeros used by the design, checked symbolically: L_g2 z2 = L_g3 z2 =
L_g2 L_g1 z2 = L_g2 L_g1^2 z2 = 0.

## Backstepping identity (Step 3)

dV4/dt, computed by the chain rule along (3) with u1 = v1*, u2 = alpha5 and free
b, bhat, bhat_dot, equals the claimed form
-(k2 z2^2 + k3 z3^2 + k4 z4^2) v1* + z4 Pi + z4 L_g3L_g1z2 bhat_dot + (bhat - b)(bhat_dot - zeta2)/gamma1
to a relative {_fmt(identity)} (50 digits).

## The paper's printed formulas against the derivation

| object | printed in | agrees, random gains (max rel. diff) | agrees, k2 = k3 | printed - derived |
|---|---|---|---|---|
{rows}

Findings:

1. (8), (9), zeta2 and Pi agree with the derivation for all gains.
2. The printed dz4/dt of Step 2 and the printed alpha5 of Step 3 carry the same
   misprint: the coefficient of z3 v1* reads (k2 k3 + k2^2 - 1 + k2^2) where the
   derivation gives (k2 k3 + k3^2 - 1 + k2^2). The difference is exactly the closed
   form in the table at every point, and vanishes for k2 = k3 -- as in Section V
   (k2 = k3 = 1), so the paper's simulation is unaffected. The generated controller
   uses the derived alpha5.
3. Lambda_1. The printed Lambda_1 = k2 z2^2 + k3 z3^2 + k4 z4^2 is what cancels the
   u~1 cross term of dV4/dt only if every term of dV4/dt scaled with u1. Solving
   for the exact cancellation, Lambda_1 = -(L_g1 + bhat L_g3) V4, which equals the
   printed one minus z4 (Pi - alpha5 L_g2 z4)/v1* (identity checked to 50 digits).
   The generated controller takes both: run-time parameter `lambda_paper` = 0
   (derived, default) or 1 (printed).
4. Other misprints seen while deriving (not numerically relevant): the Step 3
   expression of dV4/dt has "bhat L_g3L_g1z2" where "bhat_dot L_g3L_g1z2" is meant;
   the Step 3 dz4/dt has "Pi_1" and "L_g3L_g1z2 bhat" for the same term; the Step 4
   chat update is printed as "chat =" for "chat_dot ="; Section V lists a gain k1
   that appears nowhere in the design.

```json findings
{block}
```

## eta_dot and the unknown b

chi needs ||eta_dot|| with eta = [v1*, alpha5]. d(alpha5)/dt is obtained by
forward automatic differentiation (CasADi `jtimes`) of the converted alpha5 along
(q_dot, bhat_dot, v1*_dot, curv' s_dot, curv'' s_dot, curv''' s_dot); `sympy.diff`
of alpha5 is not used. q_dot depends on the unknown b through
theta_dot = -curv u1 + b u1 (1 - curv d) tan(beta)/cos(theta). The controller does
not use the true b: d(alpha5)/dt is affine in b, so its absolute value is convex in
b and its maximum over [b_l, b_u] = [1/l_max, 1/l_min] is attained at an end point.
chi uses sqrt(v1*_dot^2 + max(|d alpha5/dt|(b_l), |d alpha5/dt|(b_u))^2), a true
bound; ||Psi_dot|| is bounded the same way. tests/test_generated_code.py checks the
AD against 50-digit numerical differentiation of the SymPy alpha5.

## Lyapunov audit of Step 4

dV5/dt is computed by automatic differentiation along the true closed loop (true
l = 1.3, r = 0.4, m = 1, I = 1, I_s = 0.05, the derived plant M, C of
docs/plant.md, the torque law (13), update laws (10) and (14) as generated) at
{audits[0].n} seeded states of the region |d| < 2.5, |theta|, |beta| < 1.2 on the
circle of Section V (v1* = 3), with u~ sampled over scales 1e-6 .. 10, and compared
with the right-hand side of (15).

| Lambda_1 | states | states with dV5/dt > (15) | max(dV5/dt - (15)) | max residual (b - bhat) u~1 L_g3 V4 | max residual of printed Lambda_1 |
|---|---|---|---|---|---|
{a_rows}

What (15) does not cover, analytically:

- **(b - bhat) u~1 L_g3 V4.** With u1 = v1* + u~1 the derivative dV4/dt gains
  u~1 (L_g1 + b L_g3) V4. Lambda_1 can only use bhat, leaving u~1 (b - bhat) L_g3 V4
  = u~1 (b - bhat)(z3 L_g3L_g1z2 + z4 L_g3 z4). The paper's dV5/dt absorbs it by
  writing u1 instead of v1* inside the update-law bracket, but the update law (10)
  that is actually used is built from zeta2 with v1*. Using u1 in (10) would make
  alpha5 depend on the measured velocity and eta_dot on the torque (an algebraic
  loop), so the generated controller keeps (10) as printed and this term stays
  uncovered by the printed argument.
- **Printed Lambda_1**: with lambda_paper = 1 the term u~1 z4 (Pi - alpha5 L_g2 z4)/v1*
  is left as well.

What the sampled states say: at every one of them dV5/dt stays below (15): the
robust term Delta contributes -chi^2 |u~|^2/(chi |u~| + delta2), which is far below
the delta2 that (15) budgets for it whenever chi |u~| is not small, and near the
origin the residuals are of higher order (L_g3L_g1z2 vanishes with beta). Random
sampling is weak evidence for an inequality, though: the states where R_b is large
and the slack of (15) small are a thin set, and the adversarial search below finds
them. Negative control of the sampled audit:
with every constant of (15) dropped ((rho + 1) delta2 and the leakage terms in
(b - b0)^2, (c - c0)^2), the same audit finds {control.violations} of {control.n}
states above the bound (max excess {_fmt(control.max_excess)}), so it does see an
inequality that does not hold.

```json audit
{audit_block}
```

## Adversarial audit of (15)

Instead of sampling, a local optimiser maximises dV5/dt - RHS(15) along the same
true closed loop (`derive/audit_search.py`): IPOPT (CasADi `nlpsol`, limited-memory
Hessian, small monotone barrier) on the SX graph, over d, theta, beta (margins
0.02 R, 0.05 rad), u~ = 10^e (cos, sin) with e in [-6, 1], v1* in [0.1, 5] m/s,
bhat, chat in their intervals, the true l, r, m, I, I_s over their ranges, the
curvature (and, on the varying-curvature path, its first three derivatives and
dv1*/dt) and, in the free-gain families, k2, k3, k4, Kp, gamma1, gamma2, delta1,
delta2, b0, c0. Starts: the best states of a random pool (u~ profiled), the states
where |b - bhat| |L_g3 V4| / chi is largest, and random points. Precision filter:
every optimum is replayed in 50-digit arithmetic on the same SX graph (its
constants restored exactly, `derive/mp_eval.py`) and kept only if double agrees to
1e-3 relative. Below, the short seeded search ({adv_n} starts per Lambda form over
{adv_families}); `make audit` runs the full one over six families, the paper's
Section V setting included (`out/audit/audit.json`).

| Lambda_1 | starts | resolved violations | worst dV5/dt - (15) | family | R_b | R_lambda | slack | searched again with R_b + R_lambda in the bound |
|---|---|---|---|---|---|---|---|---|
{adv_rows}

(15) fails for the paper's law, and R_b accounts for the failure: at the worst
state excess = R_b + R_lambda - slack with slack > 0 (R_lambda = 0 for the derived
Lambda_1), and the same search with R_b + R_lambda added to the bound finds no
violation. The worst states lie on the edges of the searched box (|d| = 0.98 R,
slow v1*, |u~| of order 10, and for the printed Lambda_1 |theta| = pi/2 - 0.05),
where |b - bhat| |L_g3 V4| outgrows the robust gain chi; `make audit` also reports
how far inside (its moderate and Section V families). Worst states:

{adv_states}

```json adversarial
{adv_block}
```

## Operation counts of the generated functions

| function | CasADi instructions | C file |
|---|---|---|
{ops}
"""
