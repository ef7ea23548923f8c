"""Write docs/derivation-report.md: what the derivation found, checked against the paper.

Run by ``make report`` (``python -m derive --report docs/derivation-report.md --report-only``).
Deterministic: seeded points, numbers rounded to three significant digits.
"""

from __future__ import annotations

import json
from dataclasses import asdict

import sympy as sp

from derive.audit import RHO, AuditResult, lyapunov_audit
from derive.audit_search import (
    SearchSettings,
    corrected_law,
    negative_control_law,
    paper_law,
    run_audit,
)
from derive.config import DeriveConfig, HFunction
from derive.controller import ControllerBuild, build_controller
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


#: The decomposition entries the report prints for the corrected law and its control.
CORR_DEC_KEYS = ("excess", "R_b", "damping", "R_b_plus_damping", "extra_bound", "young_gap",
                 "slack15", "R_lambda")
CORR_STATE_KEYS = ("d", "theta", "beta", "u_tilde1", "v1_ref", "bhat", "l", "curv0", "p_k_b",
                   "p_k2", "p_k3", "p_delta2")


def corrected_summary(build: ControllerBuild) -> list[dict]:
    """The short seeded search of the corrected law and of its negative control."""
    laws = [corrected_law(), negative_control_law()]
    res = run_audit(ADVERSARIAL_SETTINGS, laws=laws, build=build)["results"]
    out = []
    for e in res:
        d = {k: _rounded(e[k]) for k in ("law", "lambda_form", "n_starts", "n_resolved",
                                          "n_violations", "worst_excess", "worst_family")}
        d["decomposition"] = {k: _rounded(e["decomposition"][k]) for k in CORR_DEC_KEYS}
        d["worst_state"] = {k: _rounded(e["worst_state"][k]) for k in CORR_STATE_KEYS}
        out.append(d)
    return out


#: The generated controller (h = tan) before the Step 4 variants (git history: the
#: manifest of the commit before 688eb28); quoted, not recomputed.
OPS_BEFORE_VARIANTS = 1386


def damping_cost(build: ControllerBuild) -> dict:
    """CasADi instructions of the derived controllers with and without the R_b damping.

    As derived (before the emission passes of derive/emission.py, which rewrite the
    graph for the MCU): ``build`` is the h = tan controller.
    """
    names = {HFunction.TAN: "nhtrack_controller", HFunction.IDENTITY: "nhtrack_controller_lin"}
    out = {}
    for h, name in names.items():
        with_ = (build.controller if h is HFunction.TAN
                 else build_controller(DeriveConfig(h=h)).controller).n_instructions()
        without = build_controller(DeriveConfig(h=h), damping=False).controller
        out[h.value] = {"function": name, "with_damping": int(with_),
                        "without_damping": int(without.n_instructions()),
                        "damping_costs": int(with_) - int(without.n_instructions())}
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
    corr = corrected_summary(build)
    corr_by = {e["law"]: e for e in corr}
    c_ok, c_neg = corr_by["corrected"], corr_by["negative_control"]
    corr_rows = "\n".join(
        f"| {e['law']} | {e['lambda_form']} | {e['n_starts']} | {e['n_resolved']} | "
        f"{e['n_violations']} | {_fmt(e['worst_excess'])} | {e['worst_family']} | "
        + " | ".join(_fmt(e["decomposition"][k]) for k in ("R_b", "damping", "extra_bound",
                                                         "young_gap", "slack15"))
        + f" | k_b = {_fmt(e['worst_state']['p_k_b'])}, d = {_fmt(e['worst_state']['d'])}, "
        f"theta = {_fmt(e['worst_state']['theta'])}, u~1 = {_fmt(e['worst_state']['u_tilde1'])}, "
        f"v1* = {_fmt(e['worst_state']['v1_ref'])}, bhat = {_fmt(e['worst_state']['bhat'])}, "
        f"l = {_fmt(e['worst_state']['l'])} |" for e in corr)
    corr_block = json.dumps(corr, indent=1, sort_keys=True)
    cost = damping_cost(build)
    cost_block = json.dumps({"instructions": cost, "before_variants": OPS_BEFORE_VARIANTS},
                            indent=1, sort_keys=True)
    ct = cost["tan"]
    passes = ", ".join(k for k, on in manifest.get("emission", {}).items() if on) or "none"
    return f"""<!-- {manifest['_stamp']} -->
# Derivation report

Everything below is computed by `derive/` (`make report` regenerates this file).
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

## A corrected law: nonlinear damping of R_b

The generated torque law has a run-time gain `k_b` >= 0 (`derive/step4.py`,
`damping_R_b`; `ControllerParams(k_b=...)`, `runtime.control.LawVariant.CORRECTED`,
and the same parameter in the exported C). `k_b = 0` is the paper's law and stays
the default for Section V; `k_b > 0` adds to the first channel of (13)

    damping_b = -k_b (b_u - b_l)^2 (L_g3 V4)^2 u~1,   b_l = 1/l_max, b_u = 1/l_min,

built only from known bounds and the computable L_g3 V4 (the derivation's
`Lg3V4`, the same one Lambda_1 uses). The proof sketch, step by step, for the
derived Lambda_1 (`lambda_paper` = 0):

1. **Where the damping enters dV5/dt.** tau = B1_hat^-1 (... + [damping_b, 0]'),
   and u~' M1 du~/dt contains u~' B1 tau. Since B1 B1_hat^-1 = diag(c/chat, 1),
   the damping contributes u~1 damping_b plus (c - chat)/chat u~1 damping_b; the
   latter is part of u~' (B1 - B1_hat) tau = (c - chat) xi_c, which the update law
   (14) cancels because xi_c is built from the applied torque tau1, damping
   included (where the projection cuts the drive, the usual projection
   inequality replaces the cancellation, as for the paper's law). So dV5/dt gains exactly u~1 damping_b = -k_b x^2 with
   x = (b_u - b_l) u~1 L_g3 V4 (checked: the audit's dV5/dt at k_b = 1 minus at
   k_b = 0 equals u~1 damping_b).
2. **The residual.** With the derived Lambda_1 the only term of dV5/dt that the
   paper's argument does not bound is R_b = (b - bhat) u~1 L_g3 V4 (derived in the
   Lyapunov audit above; the adversarial search with R_b added to the bound finds
   nothing else).
3. **The projection bounds the estimation error.** b = 1/l lies in [b_l, b_u] by
   assumption, and the projection of (10) (emitted in its sliding form) keeps
   bhat(t) in [b_l, b_u] for bhat(0) there; so |b - bhat| <= b_u - b_l and
   R_b <= |b - bhat| |u~1 L_g3 V4| <= |x|.
4. **Young's inequality.** |x| <= k_b x^2 + 1/(4 k_b), because
   k_b x^2 - |x| + 1/(4 k_b) = k_b (|x| - 1/(2 k_b))^2 >= 0. Hence
   R_b + u~1 damping_b <= |x| - k_b x^2 <= 1/(4 k_b), for every state, tight where
   |b - bhat| = b_u - b_l and |x| = 1/(2 k_b).
5. **The analogue of (15).** Every other term is bounded exactly as in the paper
   (the robust term by Polycarpou's lemma, the leakage by completing squares):

       dV5/dt <= -(k2 z2^2 + k3 z3^2 + k4 z4^2) v1* - u~' Kp u~
                 - delta1/(2 gamma1) (bhat - b)^2 - delta1/(2 gamma2) (chat - c)^2
                 + delta1/(2 gamma1) (b - b0)^2 + delta1/(2 gamma2) (c - c0)^2
                 + (rho + 1) delta2 + 1/(4 k_b)

   with k2, k3, k4 > 0 the backstepping gains, v1* >= eps_v > 0 the speed
   reference, Kp > 0 the velocity-error gain, gamma1, gamma2 > 0 the adaptation
   gains, delta1 > 0 the leakage and b0, c0 its centres, delta2 > 0 the width of
   the robust term, rho = {RHO} (rho = exp(-(rho + 1))) and k_b > 0 the damping
   gain. The negative terms are those of (15), so Theorem 1's argument goes
   through with its constant raised by 1/(4 k_b): uniform ultimate boundedness
   with a ball that shrinks as k_b grows (towards the paper's for k_b -> inf),
   at the price of a torque growing with (L_g3 V4)^2 u~1.
6. **Printed Lambda_1.** With `lambda_paper` = 1 dV5/dt also contains
   R_lambda = u~1 (Lambda_1,printed - Lambda_1,derived), which does not carry the
   factor (b - bhat) and which the damping does not cover (the search above finds
   it up to ~1e19 at the box edges). The corrected law is the damping **with the
   derived Lambda_1**; its audit searches that form only.

The same adversarial search, run on the corrected law against the bound above
(`Law` `corrected`: k_b = 1 in the paper-gain families, k_b in [0.1, 10] searched
in the free-gain ones), and on a negative control (`negative_control`: k_b = 0.1
with the claimed constant halved, 1/(8 k_b); Young's inequality is tight, so the
search must find up to 1/(8 k_b) = 1.25 wherever the rest of the slack of (15) is
smaller). Short seeded search, {adv_n} starts per law over {adv_families}; the
decomposition is excess = R_b + damping - extra bound - slack15 (R_lambda = 0),
`damping` = u~1 damping_b, `young` = R_b + damping - extra bound (<= 0 by step 4
for the corrected law), `slack15` = what (15) leaves once R_b and the damping are
taken out (>= 0 by the paper's argument):

| law | Lambda_1 | starts | resolved | violations | worst excess | family | R_b | damping | extra bound | young | slack15 | worst state |
|---|---|---|---|---|---|---|---|---|---|---|---|---|
{corr_rows}

The corrected law: no state above its bound, every optimum resolved in 50 digits
(worst excess {_fmt(c_ok['worst_excess'])}: Young's inequality close to tight,
young = {_fmt(c_ok['decomposition']['young_gap'])}, with the slack of (15) left over).
The negative control: {c_neg['n_violations']} resolved violation(s), worst
{_fmt(c_neg['worst_excess'])}, where young = {_fmt(c_neg['decomposition']['young_gap'])}
of the possible 1.25 exceeds the slack {_fmt(c_neg['decomposition']['slack15'])}: the
search does find an inequality that does not hold. `make audit` runs the full
search of both over the six families (`out/audit/audit.json`).

```json corrected
{corr_block}
```

### What the correction costs

Operations: the damping costs {ct['damping_costs']} CasADi instructions in the derived
controller ({ct['with_damping']} with it, {ct['without_damping']} from the same derivation
with the damping left out, `build_controller(..., damping=False)`;
h = identity: {cost['identity']['with_damping']} vs {cost['identity']['without_damping']}):
L_g3 V4 is already computed for Lambda_1, so the damping is a square, three
products and an addition (plus its diagnostic). All Step 4 variants together
(sampled-data boundary layer, damping, torque limits with held adaptation,
plausibility flag, sliding projection, the offset-free law's offset estimates,
docs/offset-free-law.md) took the controller from
{OPS_BEFORE_VARIANTS} to {ct['with_damping']} instructions.

What the damping changes along Section V is a simulation, so it is not computed here
(`derive/` never runs the simulator): `make corrected` runs the paper's law and k_b = 1
on the reference integrator and writes docs/corrected-law.md. In short: the same final
errors to seven digits, the same peak torques (73.98 / 47.29 N m), RMS torques after
the transient within 1e-5 relative, |damping_b| <= 7.1e-4 over the run.

```json correction_cost
{cost_block}
```

## The offset-free law

`LawVariant.OFFSET_FREE` is a third point of the same generated law: delta1 = 0
(adaptation of 1/l by projection alone), the R_b damping above, and estimates what of
the constant part of the unknown dynamics per velocity channel, added inside
B1_hat^-1 [...] of (13) with the update law that `derive.step4.update_law_offset`
solves from dV5/dt (what_dot = -gamma_w u~, projected onto |what_i| <= w_max_i) and
chi raised by sup ||w0|| over that box (`offset_norm_bound`). Inert at gamma_w = w_max
= 0 (the other variants). Its derivation, proof, ultimate bound, steady state, audit
(`make audit`) and closed-loop figures (`make offset-free`) are in
docs/offset-free-law.md.

## Operation counts of the generated functions

As emitted (after the emission passes of derive/emission.py: {passes}):

| function | CasADi instructions | C file |
|---|---|---|
{ops}
"""
