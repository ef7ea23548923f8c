"""Evaluate a CasADi SX function in arbitrary precision (mpmath), instruction by instruction.

The adversarial audit needs to know whether an excess found in double precision is
real or rounding: dV5/dt and the bound (15) are sums of terms that cancel by design
(Lambda cancels the cross terms, the update laws cancel the parameter terms). The
closed loop's dV5/dt cannot be re-derived in SymPy (it contains d(alpha5)/dt, whose
``sympy.diff`` is out of reach, and the plant's AD), but the SX graph that double
precision evaluates can be replayed exactly: the same operations, in 50-digit
arithmetic. Constants of the graph that are short rationals (0.2785, 1/2) or
rational multiples of pi are restored to their exact values, so what is evaluated is
the mathematical expression at the given (double) inputs, not its double rounding.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

import casadi as ca
import mpmath

_BINARY = {
    ca.OP_ADD: lambda a, b: a + b,
    ca.OP_SUB: lambda a, b: a - b,
    ca.OP_MUL: lambda a, b: a * b,
    ca.OP_DIV: lambda a, b: a / b,
    ca.OP_POW: lambda a, b: a**b,
    ca.OP_CONSTPOW: lambda a, b: a**b,
    ca.OP_LT: lambda a, b: mpmath.mpf(a < b),
    ca.OP_LE: lambda a, b: mpmath.mpf(a <= b),
    ca.OP_EQ: lambda a, b: mpmath.mpf(a == b),
    ca.OP_NE: lambda a, b: mpmath.mpf(a != b),
    ca.OP_AND: lambda a, b: mpmath.mpf(bool(a) and bool(b)),
    ca.OP_OR: lambda a, b: mpmath.mpf(bool(a) or bool(b)),
    ca.OP_IF_ELSE_ZERO: lambda c, x: x if c != 0 else mpmath.mpf(0),
    ca.OP_FMIN: lambda a, b: min(a, b),
    ca.OP_FMAX: lambda a, b: max(a, b),
    ca.OP_ATAN2: mpmath.atan2,
    ca.OP_HYPOT: mpmath.hypot,
    ca.OP_COPYSIGN: lambda a, b: abs(a) if b >= 0 else -abs(a),
}
_UNARY = {
    ca.OP_ASSIGN: lambda a: a,
    ca.OP_NEG: lambda a: -a,
    ca.OP_SQ: lambda a: a * a,
    ca.OP_TWICE: lambda a: 2 * a,
    ca.OP_INV: lambda a: 1 / a,
    ca.OP_SQRT: mpmath.sqrt,
    ca.OP_EXP: mpmath.exp,
    ca.OP_LOG: mpmath.log,
    ca.OP_SIN: mpmath.sin,
    ca.OP_COS: mpmath.cos,
    ca.OP_TAN: mpmath.tan,
    ca.OP_ASIN: mpmath.asin,
    ca.OP_ACOS: mpmath.acos,
    ca.OP_ATAN: mpmath.atan,
    ca.OP_SINH: mpmath.sinh,
    ca.OP_COSH: mpmath.cosh,
    ca.OP_TANH: mpmath.tanh,
    ca.OP_ASINH: mpmath.asinh,
    ca.OP_FABS: abs,
    ca.OP_SIGN: mpmath.sign,
    ca.OP_NOT: lambda a: mpmath.mpf(a == 0),
    ca.OP_FLOOR: mpmath.floor,
    ca.OP_CEIL: mpmath.ceil,
}


def exact_constant(c: float) -> mpmath.mpf:
    """The exact value a double constant of the graph stands for, at the current precision.

    A short rational (denominator <= 10^4, e.g. 0.2785 = 557/2000) or a short rational
    multiple of pi (pi/2, 2/pi) whose double rounding is ``c`` is taken exactly;
    any other constant is taken as the double it is.
    """
    if not math.isfinite(c) or c == int(c):
        return mpmath.mpf(c)
    fr = Fraction(c).limit_denominator(10**4)
    if float(fr) == c:
        return mpmath.mpf(fr.numerator) / fr.denominator
    for k in (1, -1, 2, -2):
        fr = Fraction(c / math.pi**k).limit_denominator(64)
        value = mpmath.mpf(fr.numerator) / fr.denominator * mpmath.pi**k
        if float(value) == c:
            return value
    return mpmath.mpf(c)


def mp_evaluate(f: ca.Function, args: Sequence[Sequence[float]], dps: int = 50
                ) -> list[list[mpmath.mpf]]:
    """Evaluate the SX function ``f`` at ``args`` (one flat sequence per input) with
    ``dps`` significant digits; returns one list of mpf per output (its nonzeros).

    The inputs are taken as the exact binary values they hold.
    """
    if not f.is_a("SXFunction"):
        raise ValueError(f"{f.name()} is not an SX function; mp_evaluate replays SX graphs")
    if len(args) != f.n_in():
        raise ValueError(f"{f.name()} takes {f.n_in()} inputs, got {len(args)}")
    out: list[list[mpmath.mpf]] = [[mpmath.mpf(0)] * f.nnz_out(i) for i in range(f.n_out())]
    with mpmath.workdps(dps):
        w: list[mpmath.mpf] = [mpmath.mpf(0)] * f.sz_w()
        for k in range(f.n_instructions()):
            op = f.instruction_id(k)
            o, i = f.instruction_output(k), f.instruction_input(k)
            if op == ca.OP_INPUT:
                w[o[0]] = mpmath.mpf(float(args[i[0]][i[1]]))
            elif op == ca.OP_OUTPUT:
                out[o[0]][o[1]] = +w[i[0]]
            elif op == ca.OP_CONST:
                w[o[0]] = exact_constant(f.instruction_constant(k))
            elif op in _BINARY:
                w[o[0]] = _BINARY[op](w[i[0]], w[i[1]])
            elif op in _UNARY:
                w[o[0]] = _UNARY[op](w[i[0]])
            else:
                raise NotImplementedError(f"mp_evaluate: CasADi operation {op} in {f.name()}")
    return out
