"""Convert SymPy expressions to CasADi SX graphs.

A memoized walk of the expression tree instead of ``lambdify``: every distinct
SymPy subexpression becomes one SX node, so shared subtrees are computed once in
the generated C (common-subexpression elimination for free), and every node type
is mapped explicitly. Unsupported nodes fail loudly; ``lambdify`` would print
``Piecewise`` as a Python ``if`` ("truth value of an SXElem") or map ``tanh`` to
``math.tanh``, which silently returns NaN on SX (see shared/NOTES.md).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import casadi as ca
import sympy as sp

_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.tanh: ca.tanh,
    sp.exp: ca.exp, sp.log: ca.log, sp.atan: ca.atan, sp.asin: ca.asin,
    sp.acos: ca.acos, sp.sinh: ca.sinh, sp.cosh: ca.cosh, sp.Abs: ca.fabs,
    sp.sign: ca.sign, sp.sec: lambda x: 1 / ca.cos(x),
}
_REL = {
    sp.StrictLessThan: ca.lt, sp.LessThan: ca.le,
    sp.StrictGreaterThan: ca.gt, sp.GreaterThan: ca.ge,
    sp.Equality: ca.eq, sp.Unequality: ca.ne,
}


class SympyToCasADi:
    """Memoizing converter bound to a symbol table.

    Parameters
    ----------
    table : Mapping[sympy.Symbol, casadi.SX]
        Value of every free symbol allowed in the converted expressions.
    """

    def __init__(self, table: Mapping[sp.Basic, ca.SX]):
        self._table = dict(table)
        self._memo: dict[sp.Basic, ca.SX] = {}

    def bind(self, symbol: sp.Basic, value: ca.SX) -> None:
        """Give a (placeholder) symbol its SX value; must happen before first use."""
        if symbol in self._memo:
            raise ValueError(f"{symbol} was already converted; bind it before use")
        self._table[symbol] = value

    def check_free_symbols(self, exprs: Iterable[sp.Expr], what: str) -> None:
        """Raise if an expression uses a symbol that is not a declared input."""
        known = set(self._table)
        for e in exprs:
            extra = sp.sympify(e).free_symbols - known
            if extra:
                raise ValueError(
                    f"{what} uses {sorted(map(str, extra))}, which are not declared inputs "
                    f"of the generated function"
                )

    def __call__(self, expr: sp.Basic) -> ca.SX:
        expr = sp.sympify(expr)
        hit = self._memo.get(expr)
        if hit is not None:
            return hit
        out = self._convert(expr)
        self._memo[expr] = out
        return out

    def matrix(self, m: sp.MatrixBase) -> ca.SX:
        rows = [[self(m[i, j]) for j in range(m.shape[1])] for i in range(m.shape[0])]
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])

    def _convert(self, e: sp.Basic) -> ca.SX:
        if e in self._table:
            return self._table[e]
        if e.is_Symbol:
            raise ValueError(f"symbol {e} has no value in the generated function's inputs")
        if e is sp.pi:
            return ca.SX(float(sp.pi.evalf(20)))
        if e.is_Number:
            return ca.SX(float(e))
        if e is sp.true:
            return ca.SX(1.0)
        if e is sp.false:
            return ca.SX(0.0)
        if e.is_Add:
            out = self(e.args[0])
            for a in e.args[1:]:
                out = out + self(a)
            return out
        if e.is_Mul:
            num = [a for a in e.args if not (a.is_Pow and a.exp.is_Number and a.exp < 0)]
            den = [1 / a for a in e.args if a.is_Pow and a.exp.is_Number and a.exp < 0]
            out = self(num[0]) if num else ca.SX(1.0)
            for a in num[1:]:
                out = out * self(a)
            for a in den:
                out = out / self(a)
            return out
        if e.is_Pow:
            base, ex = e.args
            if ex == sp.Rational(1, 2):
                return ca.sqrt(self(base))
            if ex.is_Integer:
                n = int(ex)
                if n < 0:
                    return 1 / self(base**-n)
                if n == 2:
                    return self(base) ** 2
                b = self(base)
                out = b
                for _ in range(n - 1):
                    out = out * b
                return out
            return ca.power(self(base), self(ex))
        if e.func in _UNARY:
            return _UNARY[e.func](self(e.args[0]))
        if e.func in _REL:
            return _REL[e.func](self(e.args[0]), self(e.args[1]))
        if isinstance(e, sp.And):
            out = self(e.args[0])
            for a in e.args[1:]:
                out = ca.logic_and(out, self(a))
            return out
        if isinstance(e, sp.Or):
            out = self(e.args[0])
            for a in e.args[1:]:
                out = ca.logic_or(out, self(a))
            return out
        if isinstance(e, sp.Not):
            return ca.logic_not(self(e.args[0]))
        if isinstance(e, sp.Max):
            out = self(e.args[0])
            for a in e.args[1:]:
                out = ca.fmax(out, self(a))
            return out
        if isinstance(e, sp.Min):
            out = self(e.args[0])
            for a in e.args[1:]:
                out = ca.fmin(out, self(a))
            return out
        if isinstance(e, sp.Piecewise):
            # Built from the last branch backwards; the last condition must be True.
            *branches, (last_val, last_cond) = e.args
            if last_cond is not sp.true:
                raise ValueError("Piecewise without an otherwise branch cannot be generated")
            out = self(last_val)
            for val, cond in reversed(branches):
                out = ca.if_else(self(cond), self(val), out)
            return out
        raise ValueError(f"cannot convert {type(e).__name__} ({e}) to CasADi")
