"""Numeric evaluation of the symbolic objects at seeded random points (mpmath, 50 digits).

Used by the verification tests and the derivation report: expressions are
compared by value at points inside the domain, never by printed shape.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence

import mpmath
import numpy as np
import sympy as sp

from derive.backstepping import b_true, bhat, bhat_dot, v1r
from derive.config import (
    EXTENSION_PARAMS,
    R,
    Ts,
    b0,
    c0,
    delta1,
    delta2,
    eps_v,
    gamma1,
    gamma2,
    k2,
    k3,
    k4,
    kp11,
    kp12,
    kp22,
    l_max,
    l_min,
    lambda_paper,
    r_max,
    r_min,
    v1,
    v2,
)
from derive.model import beta, curv_syms, d, s, substitute_curvature, theta
from derive.step4 import (
    chat,
    chat_rate_full,
    eta_dot_bound,
    psi_dot_bound,
    v1r_dot,
    what1,
    what2,
)

DPS = 50
u2_free = sp.Symbol("u2", real=True)

#: Every symbol a derived expression may contain, in a fixed order.
ALL_SYMBOLS: tuple[sp.Symbol, ...] = (
    s, d, theta, beta, *curv_syms, bhat, chat, what1, what2, b_true, v1r, v1r_dot, bhat_dot,
    u2_free, v1, v2,
    k2, k3, k4, kp11, kp12, kp22, gamma1, gamma2, delta1, delta2, b0, c0,
    l_min, l_max, r_min, r_max, R, eps_v, lambda_paper, eta_dot_bound, psi_dot_bound,
    *EXTENSION_PARAMS, Ts, chat_rate_full,
)


def mp_function(expr: sp.Expr, extra: Sequence[sp.Symbol] = ()) -> Callable[[dict], mpmath.mpf]:
    """Compile an expression to an mpmath function of a point dict {symbol: value}."""
    e = substitute_curvature(sp.sympify(expr), evaluate=False)
    syms = ALL_SYMBOLS + tuple(extra)
    missing = e.free_symbols - set(syms)
    if missing:
        raise ValueError(f"expression has symbols without values: {sorted(map(str, missing))}")
    f = sp.lambdify(syms, e, modules="mpmath", cse=True)

    def call(point: dict) -> mpmath.mpf:
        # Never lower the precision: mpmath.diff raises it for its own steps.
        with mpmath.workdps(max(DPS, mpmath.mp.dps)):
            return f(*[mpmath.mpf(point[x]) for x in syms])

    return call


#: Values of EXTENSION_PARAMS at which the law is the paper's: kappa_ts = 0, m_min,
#: Is_min (unused then), k_b = 0, no torque limit, no plausibility limit, no offset
#: compensation (gamma_w = w_max = 0).
EXTENSION_INERT: tuple[float, ...] = (0.0, 0.5, 0.025, 0.0, 1e30, 1e30, 1e30,
                                      0.0, 0.0, 0.0, 0.0)


def random_points(seed: int, n: int, *, equal_k: bool = False, margin: float = 0.9
                  ) -> Iterator[dict]:
    """Seeded random points inside the domain, with random gains.

    ``equal_k`` forces k3 = k2 (the case where the paper's printed formulas agree).
    ``margin`` < 1 keeps |d| < margin R, |theta|, |beta| < margin pi/2.
    """
    rng = np.random.default_rng(seed)
    for _ in range(n):
        Rv = rng.uniform(2.0, 10.0)
        lmin, lmax = sorted(rng.uniform(0.5, 2.0, 2)) + np.array([0.0, 0.1])
        rmin, rmax = sorted(rng.uniform(0.1, 0.8, 2)) + np.array([0.0, 0.05])
        kk2 = rng.uniform(0.3, 3.0)
        pt = {
            s: rng.uniform(0, 30), d: rng.uniform(-margin, margin) * Rv,
            theta: rng.uniform(-margin, margin) * np.pi / 2,
            beta: rng.uniform(-margin, margin) * np.pi / 2,
            curv_syms[0]: rng.uniform(-0.9, 0.9) / Rv,
            curv_syms[1]: rng.normal(0, 0.05), curv_syms[2]: rng.normal(0, 0.05),
            curv_syms[3]: rng.normal(0, 0.05),
            bhat: rng.uniform(1 / lmax, 1 / lmin), chat: rng.uniform(1 / rmax, 1 / rmin),
            what1: 0.0, what2: 0.0,  # inside the box |what_i| <= w_max_i = 0 (inert)
            b_true: rng.uniform(1 / lmax, 1 / lmin), v1r: rng.uniform(0.5, 5.0),
            v1r_dot: rng.normal(0, 0.5), bhat_dot: rng.normal(0, 1.0), u2_free: rng.normal(0, 2),
            v1: rng.normal(0, 3), v2: rng.normal(0, 1),
            k2: kk2, k3: kk2 if equal_k else rng.uniform(0.3, 3.0), k4: rng.uniform(0.3, 3.0),
            kp11: rng.uniform(0.5, 3), kp12: rng.uniform(-0.2, 0.2), kp22: rng.uniform(0.5, 3),
            gamma1: rng.uniform(0.2, 3), gamma2: rng.uniform(0.2, 3),
            delta1: rng.uniform(0.01, 1), delta2: rng.uniform(0.01, 1),
            b0: rng.uniform(1 / lmax, 1 / lmin), c0: rng.uniform(1 / rmax, 1 / rmin),
            l_min: lmin, l_max: lmax, r_min: rmin, r_max: rmax, R: Rv,
            eps_v: 0.1, lambda_paper: 0.0,
            eta_dot_bound: abs(rng.normal(0, 3)), psi_dot_bound: abs(rng.normal(0, 1)),
            # The Step 4 extensions at their paper values (inert), Ts = 0; the tests
            # of the extensions set their own.
            **{sym: val for sym, val in zip(EXTENSION_PARAMS, EXTENSION_INERT, strict=True)},
            Ts: 0.0, chat_rate_full: rng.normal(0, 1.0),
        }
        # 1 - curv d > 0 is part of the domain; keep a margin.
        if 1 - pt[curv_syms[0]] * pt[d] < 0.1:
            pt[curv_syms[0]] = 0.5 * (1 - 0.1) / pt[d] if pt[d] != 0 else 0.0
        yield pt


def rel_diff(a, b) -> float:
    """|a - b| / max(1, |a|, |b|): relative for large values, absolute near zero."""
    return float(abs(a - b) / max(1, abs(a), abs(b)))
