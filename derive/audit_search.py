"""Adversarial audit of Step 4: search for the states where dV5/dt exceeds a law's bound.

derive.audit samples states at random; an inequality fails on thin sets that random
sampling misses. Here a local optimiser (IPOPT, through CasADi's ``nlpsol``, on the
SX graph of :func:`derive.audit.closed_loop_function`) maximises

    excess = dV5/dt - RHS(15) - extra_bound(law)

from many seeds over the admissible region, the true robot included. Every local
optimum is then replayed in 50-digit arithmetic (:mod:`derive.mp_eval`): one whose
double-precision excess is not confirmed to 1e-3 relative is discarded as
unresolved, so a reported excess is never rounding.

A *law* is configuration (:class:`Law`): parameter overrides of the generated
controller (e.g. a damping gain) and the term its proof adds to the bound (15).
``python -m derive.audit_search --out out/audit`` (``make audit``) searches every law
of :func:`default_laws` and writes ``audit.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import casadi as ca
import mpmath
import numpy as np

from derive.audit import (
    CLOSED_LOOP_INPUTS,
    CLOSED_LOOP_OUTPUTS,
    audit_parameters,
    closed_loop_function,
    paper_params,
)
from derive.config import DeriveConfig, HFunction
from derive.controller import DIAG_NAMES, ControllerBuild, build_controller
from derive.mp_eval import mp_evaluate

#: A law's extra bound term, built from the named quantities of the closed loop:
#: every controller parameter by name, ``b`` and ``c`` (the truth) and the outputs
#: of :func:`derive.audit.closed_loop_function` (``R_b``, ``R_lambda``, ``Lg3V4``, ...).
ExtraBound = Callable[[Mapping[str, ca.SX]], ca.SX]


@dataclass(frozen=True)
class Law:
    """A control law under audit and the bound its proof claims.

    Parameters
    ----------
    name : str
        ``paper``, ``corrected``, ``negative_control`` (the key in audit.json).
    overrides : mapping of str to float
        Controller parameters this law sets (names of ``ControllerBuild.params``),
        on top of the paper's values.
    free : mapping of str to (float, float)
        Parameters of the law searched over a range in the free-gain families
        (they keep their ``overrides`` value in the paper-gain families).
    extra_bound : callable or None
        The term added to the right-hand side of (15) by the law's proof, e.g.
        ``1/(4 k_b)`` for a Young's-inequality damping term; None for the paper.
    lambda_forms : tuple of float
        The values of ``lambda_paper`` searched (0: derived Lambda_1, 1: printed).
    attribution : bool
        Also search the same law with R_b + R_lambda added to its bound: if that
        finds nothing, the violations are these terms and nothing else.
    offset : bool
        The law compensates a constant part w0 of the unknown dynamics (the
        offset-free law): V5 holds sum_i (what_i - w0_i)^2 / (2 gamma_w,i), and the
        search also runs over what, w0 (both in the box |.| <= w_max) and a constant
        force on the true robot within the bound f_G.
    offset_sign : float
        +1, or -1 to flip the sign of the offset estimates' update law along the
        closed loop (a negative control).

    A searched gain that the law sets in ``overrides`` (and not in ``free``) keeps
    that value in every family (the offset-free law's delta1 = 0).
    """

    name: str
    overrides: Mapping[str, float] = field(default_factory=dict)
    free: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    extra_bound: ExtraBound | None = None
    lambda_forms: tuple[float, ...] = (0.0, 1.0)
    attribution: bool = False
    description: str = ""
    offset: bool = False
    offset_sign: float = 1.0

    def __post_init__(self) -> None:
        for lp in self.lambda_forms:
            if lp not in (0.0, 1.0):
                raise ValueError(f"Law {self.name}: lambda_forms entry {lp!r}; allowed 0 or 1")
        for name, (lo, hi) in self.free.items():
            if not (0 < lo <= hi):
                raise ValueError(f"Law {self.name}: free range of {name} ({lo}, {hi}) must "
                                 "satisfy 0 < lo <= hi (searched on a log scale)")
        if self.offset_sign not in (1.0, -1.0):
            raise ValueError(f"Law {self.name}: offset_sign {self.offset_sign!r}; allowed 1 "
                             "or -1")
        if self.offset_sign != 1.0 and not self.offset:
            raise ValueError(f"Law {self.name}: offset_sign = -1 needs offset = True")


def paper_law() -> Law:
    """The law (13) as printed (with the derived or printed Lambda_1), bound (15)."""
    return Law("paper", attribution=True,
               description="torque law (13), update laws (10), (14); bound (15)")


def corrected_law(k_b: float = 1.0, k_b_range: tuple[float, float] = (0.1, 10.0)) -> Law:
    """Nonlinear damping -k_b (b_u - b_l)^2 (L_g3 V4)^2 u~1 added to (13); bound (15) + 1/(4 k_b).

    Needs the run-time parameter ``k_b`` in the generated controller. The damping
    covers R_b only, so the printed Lambda_1 (whose residual it does not cover) is
    not searched.
    """
    return Law("corrected", overrides={"k_b": k_b}, free={"k_b": k_b_range},
               extra_bound=lambda n: 1 / (4 * n["k_b"]), lambda_forms=(0.0,),
               description="(13) with the R_b damping; bound (15) + 1/(4 k_b)")


def negative_control_law(k_b: float = 0.1, mode: str = "halved") -> Law:
    """The corrected law with its proof weakened, so that the search must fail it.

    ``mode="halved"``: the corrected law at a fixed ``k_b`` with the claimed constant
    halved, 1/(8 k_b). Young's inequality is tight where |b - bhat| = b_u - b_l and
    |u~1 L_g3 V4| (b_u - b_l) = 1/(2 k_b), so the search must find the gap 1/(8 k_b)
    wherever the rest of the slack of (15) is smaller; that slack is about
    (rho + 1) delta2 = 0.128 at the paper's gains, hence the default k_b = 0.1
    (gap 1.25; at k_b = 1 the gap 0.125 is not reliably larger). ``mode="removed"``:
    the damping is switched off (k_b = 0) while the bound still claims 1/(4 k_b).
    """
    if mode == "halved":
        return Law("negative_control", overrides={"k_b": k_b},
                   extra_bound=lambda n: 1 / (8 * n["k_b"]), lambda_forms=(0.0,),
                   description=f"corrected law at k_b = {k_b}, claimed constant halved: "
                               "1/(8 k_b)")
    if mode == "removed":
        return Law("negative_control", overrides={"k_b": 0.0},
                   extra_bound=lambda n: ca.SX(1 / (4 * k_b)), lambda_forms=(0.0,),
                   description=f"damping removed (k_b = 0), bound still + 1/(4*{k_b})")
    raise ValueError(f"negative_control_law: mode={mode!r}; allowed 'halved', 'removed'")


#: Ranges of the offset-free law's own parameters in the free-gain families (log10).
OFFSET_FREE_RANGES: dict[str, tuple[float, float]] = {
    "k_b": (0.1, 10.0), "gamma_w1": (0.1, 1e4), "gamma_w2": (0.1, 1e4),
    "w_max1": (0.05, 20.0), "w_max2": (0.05, 20.0), "g_slope_max": (0.01, 2.0),
}
#: The bound f_G = m_max g_slope_max [N] the offset-free law's paper-gain families
#: give the true robot's constant force (g_slope_max = 0.5 m/s^2 with m_max = 2: 1 N).
OFFSET_FREE_G_SLOPE_MAX = 0.5


def offset_free_law(offset_sign: float = 1.0) -> Law:
    """The offset-free law: delta1 = 0, the R_b damping, offset estimates what.

    Its values are the variant's (:data:`derive.config.LAW_VARIANTS`, ``offset_free``),
    with a constant force on the true robot of up to f_G = m_max g_slope_max (the
    bound chi covers). Its bound is the corrected law's, (15) + 1/(4 k_b) at delta1 = 0:
    the offset estimates' cross term cancels (up to the projection, <= 0) and the
    robust term, with chi raised by sup ||w0||, dominates the rest of the unknown
    dynamics. ``offset_sign = -1``: its negative control (the update law of what
    sign-flipped, so the cross term doubles).
    """
    from derive.config import LAW_VARIANTS

    values = dict(LAW_VARIANTS["offset_free"])
    values.pop("kappa_ts")  # Ts = 0 in this search: the sampled layer is inert
    values["g_slope_max"] = OFFSET_FREE_G_SLOPE_MAX
    control = offset_sign != 1.0
    return Law(
        "offset_free_negative_control" if control else "offset_free", overrides=values,
        free={} if control else dict(OFFSET_FREE_RANGES),
        extra_bound=lambda n: 1 / (4 * n["k_b"]), lambda_forms=(0.0,), offset=True,
        offset_sign=offset_sign,
        description=("offset-free law with the update law of what sign-flipped; bound "
                     "(15) + 1/(4 k_b)" if control else
                     "offset-free law (delta1 = 0, R_b damping, offset estimates what); "
                     "bound (15) + 1/(4 k_b)"))


def default_laws(build: ControllerBuild) -> list[Law]:
    """The laws ``make audit`` searches: the paper's, the corrected law with its
    negative control once the controller has the damping gain ``k_b``, and the
    offset-free law with its negative control once it has the offset estimates."""
    laws = [paper_law()]
    if "k_b" in build.params:
        laws += [corrected_law(), negative_control_law()]
    if "gamma_w1" in build.params:
        laws += [offset_free_law(), offset_free_law(offset_sign=-1.0)]
    return laws


def residuals_subtracted(law: Law) -> Law:
    """``law`` with R_b + R_lambda added to its bound (the attribution search)."""
    extra = law.extra_bound

    def bound(n: Mapping[str, ca.SX]) -> ca.SX:
        return n["R_b"] + n["R_lambda"] + (extra(n) if extra else 0)

    return replace(law, name=f"{law.name}_residuals_subtracted", extra_bound=bound,
                   attribution=False)


# --- the search space ---------------------------------------------------------------

#: Controller parameters that the free-gain families search (the rest are fixed).
SEARCHED_GAINS: tuple[str, ...] = ("k2", "k3", "k4", "kp11", "kp22", "gamma1", "gamma2",
                                   "delta1", "delta2", "b0", "c0")
@dataclass(frozen=True)
class Var:
    """One search variable: physical range [lo, hi], searched linearly or in log10."""

    name: str
    lo: float
    hi: float
    log: bool = False

    def __post_init__(self) -> None:
        if not (self.lo <= self.hi) or (self.log and self.lo <= 0):
            raise ValueError(f"Var {self.name}: range [{self.lo}, {self.hi}] is not allowed"
                             f"{' on a log scale' if self.log else ''}")


@dataclass(frozen=True)
class Margins:
    """How far inside the domain the search stays (the controller is singular on its edge)."""

    d: float = 0.02  #: |d| <= (1 - d) R
    angle: float = 0.05  #: |theta|, |beta| <= pi/2 - angle [rad]
    curv: float = 0.02  #: |curv| <= (1 - curv)/R


@dataclass(frozen=True)
class Family:
    """A region of the search: path kind and gain choice; a fixed variable has lo = hi."""

    name: str
    vars: tuple[Var, ...]

    def bounds(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        by = {v.name: v for v in self.vars}
        missing = [n for n in names if n not in by]
        if missing:
            raise ValueError(f"Family {self.name} has no range for {missing}")
        return (np.array([by[n].lo for n in names], float),
                np.array([by[n].hi for n in names], float))


def _fixed(name: str, value: float, log: bool = False) -> Var:
    return Var(name, value, value, log)


def families(law: Law, margins: Margins = Margins()) -> list[Family]:
    """Circle and varying-curvature paths, each with the paper's gains and with free gains.

    State: d, theta, beta within the margins; u~ = 10^e (cos phi, sin phi) with
    e in [-6, 1]; v1* in [0.1, 5] m/s (log; eps_v = 0.1); bhat, chat over their
    intervals. True robot: l in [0.8, 1.4], r in [0.2, 0.6], m, I in [0.5, 2]
    (the bound functions assume m, I <= 2), I_s in [0.01, 0.1] (<= Is_max).
    Circle: curv constant in |curv| <= (1 - margin)/R, v1* constant. Varying:
    curv', curv'', curv''' in [-0.2, 0.2] (per m^2, m^3, m^4; the sinusoidal
    scenario reaches 0.063, 0.026, 0.011) and dv1*/dt in [-1, 1] m/s^2.
    Offset-free laws also search what and w0 over their box |.| <= w_max and a
    constant force on the true robot, ||force|| <= f_G = m_max g_slope_max (the bound
    the robust term covers).
    Free gains: k2, k3, k4, Kp = diag(kp11, kp22), gamma1, gamma2 in [0.2, 5],
    delta1, delta2 in [0.01, 1] (log), b0, c0 inside their intervals (5 % margin),
    plus the law's own ``free`` ranges. Two narrowed circle families with the
    paper's gains: ``moderate`` (|d| <= R/2, |theta|, |beta| <= 1, |u~| <= 1) and
    ``section_v`` (Section V's robot, circle and v1* = 3; the state is free).
    """
    pp = paper_params(0.0)
    R = pp["R"]
    bl, bu = 1 / pp["l_max"], 1 / pp["l_min"]
    cl, cu = 1 / pp["r_max"], 1 / pp["r_min"]
    a = math.pi / 2 - margins.angle
    kmax = (1 - margins.curv) / R
    state = (
        Var("d_over_R", -(1 - margins.d), 1 - margins.d), Var("theta", -a, a),
        Var("beta", -a, a), Var("log10_ut", -6.0, 1.0), Var("ut_angle", -2 * math.pi,
                                                             2 * math.pi),
        Var("v1_ref", 0.1, 5.0, log=True), Var("bhat", bl, bu), Var("chat", cl, cu),
        Var("l", 0.8, 1.4), Var("r", 0.2, 0.6), Var("m", 0.5, 2.0), Var("I", 0.5, 2.0),
        Var("I_s", 0.01, 0.1), Var("curv0", -kmax, kmax),
    )
    circle = (_fixed("curv1", 0.0), _fixed("curv2", 0.0), _fixed("curv3", 0.0),
              _fixed("v1_ref_dot", 0.0))
    varying = (Var("curv1", -0.2, 0.2), Var("curv2", -0.2, 0.2), Var("curv3", -0.2, 0.2),
               Var("v1_ref_dot", -1.0, 1.0))
    law_fixed = tuple(_fixed(n, v, log=n in law.free) for n, v in law.overrides.items()
                      if n in law.free)
    # A searched gain the law sets (the offset-free law's delta1 = 0) keeps its value.
    pinned = {n: v for n, v in law.overrides.items() if n in SEARCHED_GAINS
              and n not in law.free}
    paper_gains = tuple(_fixed(n, pinned.get(n, pp[n]),
                               log=n not in ("b0", "c0") and n not in pinned)
                        for n in SEARCHED_GAINS) + law_fixed
    db, dc = 0.05 * (bu - bl), 0.05 * (cu - cl)
    free_gains = tuple(
        Var(n, 0.2, 5.0, log=True) for n in ("k2", "k3", "k4", "kp11", "kp22", "gamma1",
                                             "gamma2")
    ) + (Var("delta1", 0.01, 1.0, log=True), Var("delta2", 0.01, 1.0, log=True),
         Var("b0", bl + db, bu - db), Var("c0", cl + dc, cu - dc)) + tuple(
        Var(n, lo, hi, log=True) for n, (lo, hi) in law.free.items())
    free_gains = tuple(_fixed(v.name, pinned[v.name]) if v.name in pinned else v
                       for v in free_gains)
    if law.offset:
        # what and w0 as fractions of the box |.| <= w_max, the force as a fraction of
        # f_G = m_max g_slope_max and an angle.
        offset_vars = (Var("what1_frac", -1.0, 1.0), Var("what2_frac", -1.0, 1.0),
                       Var("w01_frac", -1.0, 1.0), Var("w02_frac", -1.0, 1.0),
                       Var("force_frac", 0.0, 1.0), Var("force_angle", -math.pi, math.pi))
        state = state + offset_vars
    circle_paper = state + circle + paper_gains
    return [
        Family("circle_paper_gains", circle_paper),
        Family("circle_free_gains", state + circle + free_gains),
        Family("varying_paper_gains", state + varying + paper_gains),
        Family("varying_free_gains", state + varying + free_gains),
        # Away from the edges: the violations are not only a corner effect.
        Family("circle_paper_gains_moderate", _narrowed(circle_paper, {
            "d_over_R": (-0.5, 0.5), "theta": (-1.0, 1.0), "beta": (-1.0, 1.0),
            "log10_ut": (-6.0, 0.0)})),
        # Section V: its robot, circle (curv = 1/5 m) and speed (v1* = 3 m/s), gains.
        Family("section_v", _narrowed(circle_paper, {
            "l": (1.3, 1.3), "r": (0.4, 0.4), "m": (1.0, 1.0), "I": (1.0, 1.0),
            "I_s": (0.05, 0.05), "curv0": (0.2, 0.2), "v1_ref": (3.0, 3.0)})),
    ]


def _narrowed(vars: tuple[Var, ...], ranges: Mapping[str, tuple[float, float]]
              ) -> tuple[Var, ...]:
    return tuple(replace(v, lo=ranges[v.name][0], hi=ranges[v.name][1]) if v.name in ranges
                 else v for v in vars)


def base_parameters(build: ControllerBuild, lambda_paper: float, law: Law) -> list[float]:
    """The controller's ``p`` vector for ``law``: Section V's values, the bound
    parameters' defaults, inert extensions, the law's overrides. Every entry must be
    given a value: a parameter this module does not know raises."""
    unknown = sorted(set(law.overrides) - set(build.params))
    if unknown:
        raise ValueError(f"Law {law.name} sets {unknown}, which the controller does not "
                         f"have; its parameters are {list(build.params)}")
    return audit_parameters(build, lambda_paper, dict(law.overrides))


# --- the NLP -------------------------------------------------------------------------

#: Names of the physical inputs that the search reports as the state.
STATE_NAMES: tuple[str, ...] = (
    "s", "d", "theta", "beta", "v1", "v2", "bhat", "chat", "what1", "what2", "v1_ref",
    "v1_ref_dot", "curv0", "curv1", "curv2", "curv3", "m", "I", "I_s", "l", "r", "slope",
    "force1", "force2", "w0_1", "w0_2", "u_tilde1",
)
#: Outputs of the excess function, in order.
TERMS: tuple[str, ...] = ("excess", "dV5", "bound15", "extra_bound", "R_b", "R_lambda",
                          "Lg3V4", "chi", "damping", "proj_w")
#: The objective is -asinh(excess / EXCESS_SCALE): same maximisers, but excesses from
#: 1e-3 to 1e12 stay on one scale for the optimiser.
EXCESS_SCALE = 1e-3


@dataclass(frozen=True)
class SearchProblem:
    """The CasADi functions of one law's search."""

    law: Law
    var_names: tuple[str, ...]
    var_log: np.ndarray
    to_inputs: ca.Function  # (t, lo, hi, pbase) -> CLOSED_LOOP_INPUTS
    terms: ca.Function  # CLOSED_LOOP_INPUTS -> TERMS
    excess_of_t: ca.Function  # (t, lo, hi, pbase) -> excess
    solver: ca.Function
    params: tuple[str, ...]


def excess_function(build: ControllerBuild, law: Law) -> ca.Function:
    """(q, v, est, ref, path, p, truth) -> TERMS, for ``law``'s bound."""
    cl = closed_loop_function(build, offset=law.offset, offset_sign=law.offset_sign)
    args = [ca.SX.sym(cl.name_in(i), cl.numel_in(i)) for i in range(cl.n_in())]
    outs = dict(zip(CLOSED_LOOP_OUTPUTS, cl(*args), strict=True))
    p, truth = args[5], args[6]
    named: dict[str, ca.SX] = {n: p[i] for i, n in enumerate(build.params)}
    named.update(outs, b=1 / truth[3], c=1 / truth[4])
    extra = ca.SX(law.extra_bound(named)) if law.extra_bound else ca.SX(0)
    excess = outs["dV5"] - outs["bound15"] - extra
    vals = [excess, outs["dV5"], outs["bound15"], extra, outs["R_b"], outs["R_lambda"],
            outs["Lg3V4"], outs["chi"], outs["damping"], outs["proj_w"]]
    return ca.Function(f"excess_{law.name}", args, vals, cl.name_in(), list(TERMS))


def _var_names(law: Law) -> tuple[str, ...]:
    return tuple(v.name for v in families(law)[1].vars)


def build_problem(build: ControllerBuild, law: Law, max_iter: int = 150) -> SearchProblem:
    """The search NLP of ``law``: maximise the excess over normalized variables t in [0, 1].

    A variable's physical value is lo + t (hi - lo) (or the same in log10); lo and hi
    are NLP parameters, so one solver serves every family (fixed variable: lo = hi).
    """
    names = _var_names(law)
    log = {v.name: v.log for f in families(law) for v in f.vars if v.lo != v.hi or v.log}
    var_log = np.array([log.get(n, False) for n in names])
    n = len(names)
    t, lo, hi = ca.SX.sym("t", n), ca.SX.sym("lo", n), ca.SX.sym("hi", n)
    pbase = ca.SX.sym("pbase", len(build.params))
    x = {}
    for i, name in enumerate(names):
        if var_log[i]:
            x[name] = 10 ** (ca.log10(lo[i]) + t[i] * (ca.log10(hi[i]) - ca.log10(lo[i])))
        else:
            x[name] = lo[i] + t[i] * (hi[i] - lo[i])
    pn = {nm: pbase[i] for i, nm in enumerate(build.params)}
    for nm in names:
        if nm in pn:
            pn[nm] = x[nm]
    p = ca.vertcat(*[pn[nm] for nm in build.params])
    R = pn["R"]
    q = ca.vertcat(0, x["d_over_R"] * R, x["theta"], x["beta"])
    if law.offset:
        wm = ca.vertcat(pn["w_max1"], pn["w_max2"])
        what = ca.vertcat(x["what1_frac"], x["what2_frac"]) * wm
        w0 = ca.vertcat(x["w01_frac"], x["w02_frac"]) * wm
        f_G = x["force_frac"] * pn["m_max"] * pn["g_slope_max"]
        force = f_G * ca.vertcat(ca.cos(x["force_angle"]), ca.sin(x["force_angle"]))
    else:
        what = w0 = force = ca.DM.zeros(2)
    est = ca.vertcat(x["bhat"], x["chat"], what)
    ref = ca.vertcat(x["v1_ref"], x["v1_ref_dot"])
    path = ca.vertcat(x["curv0"], x["curv1"], x["curv2"], x["curv3"])
    truth = ca.vertcat(x["m"], x["I"], x["I_s"], x["l"], x["r"], 0)
    a5 = build.controller(q=q, v=ca.DM.zeros(2), est=est, ref=ref, path=path, p=p,
                          Ts=0)["diag"][DIAG_NAMES.index("alpha5")]
    rad = 10 ** x["log10_ut"]
    ut = ca.vertcat(rad * ca.cos(x["ut_angle"]), rad * ca.sin(x["ut_angle"]))
    psi11 = (1 - path[0] * q[1]) / ca.cos(q[2])
    v = ca.vertcat((ref[0] + ut[0]) * psi11, a5 + ut[1])
    to_inputs = ca.Function("to_inputs", [t, lo, hi, pbase],
                            [q, v, est, ref, path, p, truth, force, w0],
                            ["t", "lo", "hi", "pbase"], list(CLOSED_LOOP_INPUTS))
    terms = excess_function(build, law)
    tv = dict(zip(TERMS, terms(q, v, est, ref, path, p, truth, force, w0), strict=True))
    excess = tv["excess"]
    # Where the suspect term can win: |b - bhat| |L_g3 V4| against the robust gain chi.
    rb_ratio = ca.fabs(1 / truth[3] - est[0]) * ca.fabs(tv["Lg3V4"]) / tv["chi"]
    excess_of_t = ca.Function("excess_of_t", [t, lo, hi, pbase], [excess, rb_ratio],
                              ["t", "lo", "hi", "pbase"], ["excess", "rb_ratio"])
    nlp = {"x": t, "p": ca.vertcat(lo, hi, pbase), "f": -ca.asinh(excess / EXCESS_SCALE)}
    opts = {
        "print_time": False, "error_on_fail": False,
        # A small, monotone barrier: the adaptive default starts with a large mu that
        # pulls every start to the middle of the box, away from the thin sets where
        # (15) is tight. A start is kept (almost) where it is and only climbs.
        "ipopt": {"print_level": 0, "sb": "yes", "hessian_approximation": "limited-memory",
                  "max_iter": max_iter, "tol": 1e-8, "acceptable_tol": 1e-6,
                  "mu_strategy": "monotone", "mu_init": 1e-6, "bound_push": 1e-8,
                  "bound_frac": 1e-8},
    }
    solver = ca.nlpsol(f"audit_{law.name}", "ipopt", nlp, opts)
    return SearchProblem(law=law, var_names=names, var_log=var_log, to_inputs=to_inputs,
                         terms=terms, excess_of_t=excess_of_t, solver=solver,
                         params=build.params)


# --- precision filter ----------------------------------------------------------------

#: Relative agreement of double with 50 digits for an optimum to count as resolved.
RESOLVED_RTOL = 1e-3
MP_DIGITS = 50


@dataclass(frozen=True)
class Candidate:
    """A local optimum: its inputs, the terms in double and in 50 digits."""

    family: str
    start: int
    inputs: tuple[tuple[float, ...], ...]
    double: dict[str, float]
    exact: dict[str, float]
    ipopt_status: str
    iterations: int

    @property
    def resolved(self) -> bool:
        return _is_resolved(self.double["excess"], self.exact)


def _is_resolved(excess_double: float, exact: Mapping[str, float]) -> bool:
    """Double agrees with the 50-digit excess to RESOLVED_RTOL (relative)."""
    ex = exact["excess"]
    return (math.isfinite(excess_double) and math.isfinite(ex)
            and abs(excess_double - ex) <= RESOLVED_RTOL * abs(ex))


def _inputs(prob: SearchProblem, t, lo, hi, pbase) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(np.array(a, float).ravel()) for a in prob.to_inputs(t, lo, hi, pbase))


def _terms(prob: SearchProblem, inputs: Sequence[Sequence[float]], dps: int | None = None
           ) -> dict[str, float]:
    if dps is None:
        vals = [float(v) for v in prob.terms(*inputs)]
    else:
        vals = [float(v[0]) for v in mp_evaluate(prob.terms, inputs, dps=dps)]
    return dict(zip(TERMS, vals, strict=True))


def state_of(inputs: Sequence[Sequence[float]], params: Sequence[str]) -> dict[str, float]:
    """Named physical state (and the parameters) of one evaluation point."""
    q, v, est, ref, path, p, truth, force, w0 = (list(map(float, a)) for a in inputs)
    psi11 = (1 - path[0] * q[1]) / math.cos(q[2])
    u1 = v[0] / psi11
    vals = q + v + est + ref + path + truth + force + w0 + [u1 - ref[0]]
    state = dict(zip(STATE_NAMES, vals, strict=True))
    state.update({f"p_{n}": x for n, x in zip(params, p, strict=True)})
    return state


# --- the search ----------------------------------------------------------------------

@dataclass(frozen=True)
class SearchSettings:
    """How hard to search, per family and Lambda form. IPOPT (``max_iter`` iterations)
    starts from ``n_top`` seeds (the best of ``n_pool`` random states, each with its
    best u~ of a profile), ``n_top_rb`` seeds (the states of ``n_pool_rb`` random ones
    where |b - bhat| |L_g3 V4| / chi is largest, u~ profiled finely), and ``n_random``
    uniformly random points. The attribution search (a law's bound plus R_b +
    R_lambda) runs over ``attribution_families`` (None: all of ``families``)."""

    n_pool: int = 1000
    n_top: int = 6
    n_pool_rb: int = 20000
    n_top_rb: int = 8
    n_random: int = 4
    max_iter: int = 200
    seed: int = 12
    families: tuple[str, ...] = ("circle_paper_gains", "circle_free_gains",
                                 "varying_paper_gains", "varying_free_gains",
                                 "circle_paper_gains_moderate", "section_v")
    #: The free-gain boxes contain the paper's gains, so they cover the paper-gain
    #: families (and the worst violations lie in them); this keeps make audit < 5 min.
    attribution_families: tuple[str, ...] | None = ("circle_free_gains",
                                                    "varying_free_gains")

    @property
    def n_starts(self) -> int:
        return self.n_top + self.n_top_rb + self.n_random

    @classmethod
    def quick(cls) -> SearchSettings:
        """The seeded short search of the test suite."""
        return cls(n_pool=200, n_top=1, n_pool_rb=4000, n_top_rb=3, n_random=0,
                   max_iter=100, families=("circle_free_gains", "varying_paper_gains"),
                   attribution_families=None)


#: The pool's profile over u~: per random state, these scales (log10 |u~|) and angles
#: (u~ = |u~| (cos, sin)) are tried and the best kept. A random u~ almost always
#: makes the robust and Kp terms dominate; the excess is tight only for a u~ matched
#: to the state, so the pool ranks states by their best u~.
PROFILE_COARSE = (np.linspace(-6.0, 1.0, 15), np.arange(4) * math.pi / 2)
PROFILE_FINE = (np.linspace(-6.0, 1.0, 36), np.arange(8) * math.pi / 4)
#: How deep into a ranking to look for resolved seeds (times the seeds wanted).
SEED_CHECKS = 4


def _eval_t(prob: SearchProblem, ts: np.ndarray, lo, hi, pbase) -> tuple[np.ndarray, ...]:
    m = ts.shape[0]
    out = prob.excess_of_t.map(m, "serial")(ts.T, np.tile(lo, (m, 1)).T,
                                             np.tile(hi, (m, 1)).T, np.tile(pbase, (m, 1)).T)
    vals = [np.array(o, float).ravel() for o in out]
    for v in vals:
        v[~np.isfinite(v)] = -np.inf
    return tuple(vals)


def _profiled(prob: SearchProblem, states: np.ndarray, profile, lo, hi, pbase
              ) -> tuple[np.ndarray, np.ndarray]:
    """Each state with its best u~ over ``profile`` (scales x angles): (points, excess)."""
    iu, ia = prob.var_names.index("log10_ut"), prob.var_names.index("ut_angle")
    grid = [((e - lo[iu]) / (hi[iu] - lo[iu]), (a - lo[ia]) / (hi[ia] - lo[ia]))
            for e in profile[0] for a in profile[1]]
    k, (ns, n) = len(grid), states.shape
    trial = np.repeat(states, k, axis=0)
    trial[:, iu] = np.tile([g[0] for g in grid], ns)
    trial[:, ia] = np.tile([g[1] for g in grid], ns)
    ex = _eval_t(prob, trial, lo, hi, pbase)[0].reshape(ns, k)
    j = ex.argmax(axis=1)
    return trial.reshape(ns, k, n)[np.arange(ns), j], ex[np.arange(ns), j]


def _resolved_seeds(prob: SearchProblem, ranked: np.ndarray, want: int, lo, hi, pbase
                    ) -> list[np.ndarray]:
    # The top of a double-precision ranking is full of states where double cannot
    # resolve the excess (chi ~ 1e30 near the margins): seed only with resolved ones.
    seeds = []
    for t in ranked[:want * SEED_CHECKS]:
        if len(seeds) == want:
            break
        inputs = _inputs(prob, t, lo, hi, pbase)
        if _is_resolved(_terms(prob, inputs)["excess"], _terms(prob, inputs, MP_DIGITS)):
            seeds.append(t)
    return seeds


def _starts(prob: SearchProblem, lo, hi, pbase, settings: SearchSettings,
            rng: np.random.Generator) -> np.ndarray:
    """The IPOPT starts of one family (normalized variables), see :class:`SearchSettings`."""
    n = len(prob.var_names)
    free = lo != hi

    def uniform(m: int) -> np.ndarray:
        return rng.uniform(size=(m, n)) * free

    seeds: list[np.ndarray] = []
    if settings.n_top:
        pts, ex = _profiled(prob, uniform(settings.n_pool), PROFILE_COARSE, lo, hi, pbase)
        seeds += _resolved_seeds(prob, pts[np.argsort(-ex)], settings.n_top, lo, hi, pbase)
    if settings.n_top_rb:
        pool = uniform(settings.n_pool_rb)
        # |b - bhat| is largest, = b_u - b_l, at two corners of (bhat, l): bhat = b_l
        # with l = l_min, bhat = b_u with l = l_max; Young's inequality for R_b is
        # tight only there. Half the pool sits on them (a uniform pool never does).
        half = settings.n_pool_rb // 2
        for name in ("bhat", "l"):
            i = prob.var_names.index(name)
            if free[i]:
                pool[:half // 2, i], pool[half // 2:half, i] = 0.0, 1.0
        ratio = _eval_t(prob, pool, lo, hi, pbase)[1]
        cand = pool[np.argsort(-ratio)[:settings.n_top_rb * SEED_CHECKS]]
        pts, ex = _profiled(prob, cand, PROFILE_FINE, lo, hi, pbase)
        seeds += _resolved_seeds(prob, pts[np.argsort(-ex)], settings.n_top_rb, lo, hi,
                                 pbase)
    seeds += list(uniform(settings.n_random))
    return np.reshape(seeds, (-1, n))


def search_family(prob: SearchProblem, family: Family, lambda_paper: float,
                  pbase: Sequence[float], settings: SearchSettings) -> list[Candidate]:
    """Multistart IPOPT over one family; every optimum replayed in 50 digits."""
    lo, hi = family.bounds(prob.var_names)
    fixed = lo == hi
    # Seeded by the family's name, so a family's result does not depend on which
    # other families are searched.
    seed = settings.seed + zlib.crc32(family.name.encode()) + int(lambda_paper)
    rng = np.random.default_rng(seed)
    starts = _starts(prob, lo, hi, np.asarray(pbase), settings, rng)
    lbx, ubx = np.zeros(len(lo)), np.where(fixed, 0.0, 1.0)
    pvec = np.concatenate([lo, hi, pbase])
    out = []
    for k, t0 in enumerate(starts):
        sol = prob.solver(x0=t0, lbx=lbx, ubx=ubx, p=pvec)
        stats = prob.solver.stats()
        t = np.clip(np.array(sol["x"]).ravel(), 0, 1)
        inputs = _inputs(prob, t, lo, hi, pbase)
        out.append(Candidate(
            family=family.name, start=k, inputs=inputs, double=_terms(prob, inputs),
            exact=_terms(prob, inputs, MP_DIGITS), ipopt_status=stats["return_status"],
            iterations=int(stats["iter_count"]),
        ))
    return out


def _decomposition(c: Candidate) -> dict[str, float]:
    """The worst excess split into the named terms of dV5/dt.

    dV5/dt = (what the paper's argument bounds by (15)) + R_b + R_lambda + damping
    + proj_w, with damping = u~1 damping_b (the corrected law's -k_b x^2, zero for the
    paper) and proj_w the projection's part of the offset estimates' terms (<= 0;
    zero without them). ``slack15`` is what (15) leaves once these are taken out
    (>= 0 if they are all it misses); ``slack`` adds the law's extra bound; so
    excess = R_b + R_lambda + damping + proj_w - slack. ``young_gap`` = R_b + damping
    - extra_bound is the part Young's inequality bounds (<= 0 for the corrected law).
    """
    e = c.exact
    rest = e["dV5"] - e["R_b"] - e["R_lambda"] - e["damping"] - e["proj_w"]
    slack15 = e["bound15"] - rest
    return {
        **{k: e[k] for k in TERMS}, "slack15": slack15, "slack": slack15 + e["extra_bound"],
        "R_b_plus_damping": e["R_b"] + e["damping"],
        "young_gap": e["R_b"] + e["damping"] - e["extra_bound"],
        "excess_minus_R_b": e["excess"] - e["R_b"],
        "excess_minus_residuals": (e["excess"] - e["R_b"] - e["R_lambda"] - e["damping"]
                                   - e["proj_w"]),
        "excess_double": c.double["excess"],
    }


def _summary(cands: list[Candidate], params: Sequence[str]) -> dict:
    resolved = [c for c in cands if c.resolved]
    best = max(resolved, key=lambda c: c.exact["excess"], default=None)
    unresolved = [c for c in cands if not c.resolved]
    res = {
        "n_starts": len(cands), "n_resolved": len(resolved),
        "n_violations": sum(c.exact["excess"] > 0 for c in resolved),
        "worst_excess": best.exact["excess"] if best else None,
        "worst_family": best.family if best else None,
        "worst_state": state_of(best.inputs, params) if best else None,
        "decomposition": _decomposition(best) if best else None,
        "worst_unresolved_excess_50_digits": max((c.exact["excess"] for c in unresolved),
                                                 default=None),
        "ipopt_status": _count(c.ipopt_status for c in cands),
    }
    return res


def _count(items) -> dict[str, int]:
    out: dict[str, int] = {}
    for it in items:
        out[it] = out.get(it, 0) + 1
    return dict(sorted(out.items()))


def run_law(build: ControllerBuild, law: Law, settings: SearchSettings,
            problem: SearchProblem | None = None) -> list[dict]:
    """Search ``law`` for each of its Lambda forms; one results entry per form."""
    prob = problem or build_problem(build, law, settings.max_iter)
    fams = {f.name: f for f in families(law)}
    entries = []
    for lp in law.lambda_forms:
        t0 = time.perf_counter()
        pbase = base_parameters(build, lp, law)
        cands: list[Candidate] = []
        by_family = {}
        for name in settings.families:
            fc = search_family(prob, fams[name], lp, pbase, settings)
            cands += fc
            by_family[name] = {k: v for k, v in _summary(fc, build.params).items()
                               if k in ("n_starts", "n_resolved", "n_violations",
                                        "worst_excess", "worst_state", "decomposition")}
        entry = {"law": law.name, "description": law.description,
                 "lambda_form": "paper" if lp else "derived", "lambda_paper": lp,
                 **_summary(cands, build.params), "by_family": by_family}
        best = _worst(cands)
        if best is not None:
            entry["worst_state"]["u_tilde2"] = _ut2(build, best)
            entry["mp_check_70_digits"] = _terms(prob, best.inputs, 70)["excess"]
        entry["wall_time_s"] = time.perf_counter() - t0
        entries.append(entry)
    return entries


def _worst(cands: list[Candidate]) -> Candidate | None:
    return max((c for c in cands if c.resolved), key=lambda c: c.exact["excess"], default=None)


def _ut2(build: ControllerBuild, c: Candidate) -> float:
    q, v, est, ref, path, p = c.inputs[:6]
    diag = build.controller(q=q, v=v, est=est, ref=ref, path=path, p=p, Ts=0)["diag"]
    return float(diag[DIAG_NAMES.index("u_tilde2")])


def run_audit(settings: SearchSettings, laws: Sequence[Law] | None = None,
              build: ControllerBuild | None = None) -> dict:
    """Search every law (and the attribution of those that ask for it)."""
    build = build or build_controller(DeriveConfig(h=HFunction.TAN))
    laws = list(laws) if laws is not None else default_laws(build)
    t0 = time.perf_counter()
    results = []
    for law in laws:
        entries = run_law(build, law, settings)
        if law.attribution:
            fams = settings.attribution_families
            attr_settings = settings if fams is None else replace(settings, families=fams)
            attr = run_law(build, residuals_subtracted(law), attr_settings)
            for e, a in zip(entries, attr, strict=True):
                e["residuals_subtracted"] = {k: a[k] for k in (
                    "n_starts", "n_resolved", "n_violations", "worst_excess", "worst_family",
                    "decomposition", "wall_time_s")}
                e["residuals_subtracted"]["families"] = list(attr_settings.families)
        results += entries
    return {"results": results, "settings": settings_dict(settings),
            "wall_time_s": time.perf_counter() - t0}


def settings_dict(s: SearchSettings) -> dict:
    return {"n_pool": s.n_pool, "n_top": s.n_top, "n_pool_rb": s.n_pool_rb,
            "n_top_rb": s.n_top_rb, "n_random": s.n_random,
            "max_iter": s.max_iter, "seed": s.seed, "families": list(s.families),
            "attribution_families": list(s.attribution_families or s.families),
            "optimiser": "IPOPT (casadi nlpsol), limited-memory Hessian, tol 1e-8, "
                         "objective -asinh(excess/1e-3), variables normalized to [0, 1]",
            "precision_filter": f"every optimum replayed in {MP_DIGITS}-digit mpmath on the "
                                f"same SX graph; resolved if double agrees to {RESOLVED_RTOL} "
                                "relative"}


def _jsonable(x):
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, mpmath.mpf):
        return float(x)
    return x


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m derive.audit_search", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("out/audit"))
    ap.add_argument("--quick", action="store_true", help="the short seeded search of the tests")
    args = ap.parse_args(argv)
    settings = SearchSettings.quick() if args.quick else SearchSettings()
    res = run_audit(settings)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "audit.json").write_text(json.dumps(_jsonable(res), indent=1) + "\n")
    for e in res["results"]:
        attr = e.get("residuals_subtracted", {})
        print(f"{e['law']:>17s} lambda={e['lambda_form']:<8s} starts={e['n_starts']:4d} "
              f"resolved={e['n_resolved']:4d} violations={e['n_violations']:4d} "
              f"worst={e['worst_excess']:.4g}"
              + (f"  (minus R_b + R_lambda: {attr['worst_excess']:.4g})" if attr else ""))
    print(f"audit: wrote {args.out / 'audit.json'} in {res['wall_time_s']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
