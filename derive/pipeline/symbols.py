"""The symbols every vehicle's design shares, named as in the paper.

SymPy symbols are equal when their names and assumptions are, so each symbol here
*is* the one of the same name in ``derive.config``, ``derive.backstepping`` and
``derive.step4`` (the paper's car): the pipeline needs none of those modules, and
an expression it derives for the car can be compared with theirs term by term.
Vehicle-specific symbols (states, unknowns, their bounds, bound parameters) live
in the vehicle's module.
"""

from __future__ import annotations

import sympy as sp

# The path: curvilinear abscissa s, signed distance d, the curvature curv(s) kept as
# an undefined function (its s-derivatives become the path-sample inputs at the end).
s, d = sp.symbols("s d", real=True)
curv = sp.Function("curv", real=True)(s)

#: The reference progress speed v1* and its time derivative.
v1r = sp.Symbol("v1r", positive=True)
v1r_dot = sp.Symbol("v1r_dot", real=True)
#: The measured quasi-velocities v = Psi(q) u (v1: speed, v2: steering-type rate).
v1, v2 = sp.symbols("v1 v2", real=True)

# Design parameters common to every vehicle (run-time inputs of the generated law).
R = sp.Symbol("R", positive=True)
kp11, kp12, kp22 = sp.symbols("kp11 kp12 kp22", real=True)
delta1, delta2 = sp.symbols("delta1 delta2", positive=True)
eps_v = sp.Symbol("eps_v", positive=True)
#: 1 selects the paper's printed Lambda_1 = sum k_i z_i^2, 0 the derived one.
lambda_paper = sp.Symbol("lambda_paper", real=True)

# Step 4 beyond the paper (inert at kappa_ts = 0 or Ts = 0, k_b = 0, tau_max = 1e30).
kappa_ts = sp.Symbol("kappa_ts", nonnegative=True)
k_b = sp.Symbol("k_b", nonnegative=True)
tau_max1, tau_max2 = sp.symbols("tau_max1 tau_max2", positive=True)
tau_plausible = sp.Symbol("tau_plausible", positive=True)
Ts = sp.Symbol("Ts", nonnegative=True)

#: Bounds of ||eta_dot|| and ||Psi_dot|| over the unknown drift parameters (by AD).
eta_dot_bound = sp.Symbol("eta_dot_bound", nonnegative=True)
psi_dot_bound = sp.Symbol("psi_dot_bound", nonnegative=True)


def chain_gain(i: int) -> sp.Symbol:
    """The gain k_i of the error z_i (k2 for z2 = h(d), as in the paper)."""
    return sp.Symbol(f"k{i}", positive=True)


def curvature_symbols(order: int) -> tuple[sp.Symbol, ...]:
    """Path-sample symbols curv0..curv<order>: curv_k = d^k curv / ds^k at the current s."""
    return sp.symbols(f"curv0:{order + 1}", real=True)


def substitute_curvature(expr, order: int, evaluate: bool = True):
    """Replace curv(s) and its s-derivatives up to ``order`` by curv0..curv<order>.

    The same substitution as ``derive.model.substitute_curvature`` with the order a
    parameter: a chain of length n differentiates curv n - 1 times in its steering
    law and once more in that law's time derivative. A derivative beyond ``order``
    raises, since the generated code would have no input for it.
    """
    too_high = [a for a in sp.preorder_traversal(expr)
                if isinstance(a, sp.Derivative) and a.expr == curv
                and a.derivative_count > order]
    if too_high:
        raise ValueError(f"curvature derivative of order > {order} in expression "
                         f"({too_high[0]}); the generated code has no input for it")
    syms = curvature_symbols(order)
    if not evaluate:
        table = {sp.Derivative(curv, (s, k)): syms[k] for k in range(order, 0, -1)}
        table[curv] = syms[0]
        with sp.evaluate(False):
            return sp.sympify(expr).xreplace(table)
    out = expr
    for k in range(order, 0, -1):
        out = out.subs(sp.Derivative(curv, (s, k)), syms[k])
    return out.subs(curv, syms[0])
