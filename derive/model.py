"""Kinematic model (3) of the paper in path coordinates, and its Lie derivatives.

The robot configuration is q = (s, d, theta, beta) = (q1, q2, q3, q4) (Section II).
The curvature of the path is kept as an undefined function ``curv(s)``: every
derivative the design produces appears as ``Derivative(curv(s), (s, k))`` and is
replaced, only at the very end, by the plain symbols ``curv0 .. curv3`` that the
generated code takes as inputs (the path sample at the current s).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

s, d, theta, beta = sp.symbols("s d theta beta", real=True)
q = sp.Matrix([s, d, theta, beta])

#: curv(s), the curvature of the reference path as an undefined function.
curv = sp.Function("curv", real=True)(s)

#: Path sample symbols: curv_k = d^k curv / ds^k at the current s.
CURV_ORDER = 3
curv_syms = sp.symbols(f"curv0:{CURV_ORDER + 1}", real=True)


@dataclass(frozen=True)
class KinematicFields:
    """The vector fields of (3): ``qdot = g1 u1 + g2 u2 + b g3 u1``."""

    g1: sp.Matrix
    g2: sp.Matrix
    g3: sp.Matrix


def kinematic_fields() -> KinematicFields:
    """Vector fields g1, g2, g3 of eq. (3), Section III.

    ``u1 = v1 cos(theta) / (1 - curv d)`` is the progress speed along the path,
    ``u2 = v2`` the steering rate and ``b = 1/l`` the unknown inverse wheelbase.
    """
    one_minus = 1 - curv * d
    g1 = sp.Matrix([1, one_minus * sp.tan(theta), -curv, 0])
    g2 = sp.Matrix([0, 0, 0, 1])
    g3 = sp.Matrix([0, 0, one_minus * sp.tan(beta) / sp.cos(theta), 0])
    return KinematicFields(g1=g1, g2=g2, g3=g3)


def lie_derivative(f: sp.Expr, field: sp.Matrix, coords: sp.Matrix = q) -> sp.Expr:
    """Lie derivative ``L_field f = (df/dq) field`` of a scalar function f.

    Parameters
    ----------
    f : sympy.Expr
        Scalar function of the coordinates.
    field : sympy.Matrix
        Column vector field, same length as ``coords``.
    coords : sympy.Matrix
        The coordinates q.
    """
    if field.shape != (len(coords), 1):
        raise ValueError(
            f"field has shape {field.shape}; a column vector of length {len(coords)} is required"
        )
    return sp.Add(*[sp.diff(f, x) * g for x, g in zip(coords, field, strict=True) if g != 0])


def u1_from_v(v1: sp.Expr) -> sp.Expr:
    """u1 = v1 cos(q3) / (1 - curv(q1) q2), Section III."""
    return v1 * sp.cos(theta) / (1 - curv * d)


def substitute_curvature(expr, evaluate: bool = True):
    """Replace curv(s) and its s-derivatives by the path-sample symbols curv0..curv3.

    Highest order first, so that ``Derivative(curv, (s, 2))`` is not mangled by
    substituting ``curv`` itself. Raises if a derivative beyond the supported
    order is left, since the generated code would have no input for it.

    ``evaluate=False`` swaps whole nodes without re-evaluating the rebuilt ones
    (``xreplace`` matches a Derivative before its curv(s)): for the torque law,
    whose Min/Max/Piecewise nodes hold large arguments, re-evaluation by ``subs``
    queries their signs and takes minutes.
    """
    too_high = [a for a in sp.preorder_traversal(expr)
                if isinstance(a, sp.Derivative) and a.expr == curv
                and a.derivative_count > CURV_ORDER]
    if too_high:
        raise ValueError(f"curvature derivative of order > {CURV_ORDER} in expression "
                         f"({too_high[0]}); the generated code has no input for it")
    if not evaluate:
        table = {sp.Derivative(curv, (s, k)): curv_syms[k] for k in range(CURV_ORDER, 0, -1)}
        table[curv] = curv_syms[0]
        with sp.evaluate(False):
            return sp.sympify(expr).xreplace(table)
    out = expr
    for k in range(CURV_ORDER, 0, -1):
        out = out.subs(sp.Derivative(curv, (s, k)), curv_syms[k])
    return out.subs(curv, curv_syms[0])
