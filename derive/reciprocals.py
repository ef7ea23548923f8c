"""Shared reciprocals: ``a / b`` for a divisor ``b`` used more than once becomes ``a * (1/b)``.

The controller's CSE'd graph divides more than a hundred times by a few dozen distinct
divisors (R, cos(theta), the path factor 1 - curv d, delta2, ...; the counts, static and
executed per step on the MCU, are in results/mcu.json). A floating-point division is
14 cycles on a Cortex-M4F (``vdiv.f32``) and about 30 on a Cortex-M7 in double
(``vdiv.f64``), a multiplication one to three, so computing each repeated divisor's
reciprocal once and multiplying is the cheapest big saving the law has on an MCU.
Division by a constant becomes multiplication by its reciprocal (folded at code
generation) whatever the count.

The rewrite is a pass over the SX algorithm of the derived function, before code
generation: the serialized CasADi function, the C (host, Python runtime, MCU) and
the compiled rollout all carry the same rewritten graph, so they stay bit-identical
with each other. Against the unrewritten law each rewritten division rounds twice
instead of once (about one unit in the last place more); the tests against the
SymPy expressions hold at their tolerance.
"""

from __future__ import annotations

from collections import Counter

import casadi as ca


def _replay(f: ca.Function, divide=None) -> tuple[list[ca.SX], list]:
    """The outputs of SX function ``f`` rebuilt instruction by instruction.

    ``divide(k, a, b)`` (if given) builds the result of the division instruction k.
    Returns (the output nonzeros per output, the divisor element of every OP_DIV).
    """
    xs = f.sx_in()
    out = [[ca.SX(0)] * f.nnz_out(i) for i in range(f.n_out())]
    work: dict[int, ca.SX] = {}
    divisors = []
    for k in range(f.n_instructions()):
        op, args, res = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            work[res[0]] = xs[args[0]].nz[args[1]]
        elif op == ca.OP_OUTPUT:
            out[res[0]][res[1]] = work[args[0]]
        elif op == ca.OP_CONST:
            work[res[0]] = ca.SX(f.instruction_constant(k))
        elif op == ca.OP_DIV:
            a, b = work[args[0]], work[args[1]]
            divisors.append(b)
            work[res[0]] = divide(len(divisors) - 1, a, b) if divide else ca.SX.binary(op, a, b)
        elif len(args) == 1:
            work[res[0]] = ca.SX.unary(op, work[args[0]])
        elif len(args) == 2:
            work[res[0]] = ca.SX.binary(op, work[args[0]], work[args[1]])
        else:
            raise NotImplementedError(f"{f.name()}: instruction {k} (op {op}) has "
                                      f"{len(args)} arguments")
    return out, divisors


def share_reciprocals(f: ca.Function) -> ca.Function:
    """``f`` with every repeated or constant divisor's reciprocal computed once.

    Same name, inputs, outputs; the other instructions are rebuilt in order.
    """
    if not f.is_a("SXFunction"):
        raise TypeError(f"{f.name()}: only SX functions can be rewritten")
    if any(f.instruction_id(k) == ca.OP_COPYSIGN for k in range(f.n_instructions())):
        raise ValueError(f"{f.name()} uses copysign, the marker of a shared reciprocal")
    _, first = _replay(f)
    # Node identity in the first replay (its elements stay alive in `first`).
    key = [d.element_hash() for d in first]
    uses = Counter(key)
    recip: dict[int, ca.SX] = {}
    shared = {i for i, k in enumerate(key) if uses[k] > 1 or first[i].is_constant()}

    def divide(i: int, a: ca.SX, b: ca.SX) -> ca.SX:
        if i not in shared:
            return ca.SX.binary(ca.OP_DIV, a, b)
        if key[i] not in recip:
            r = ca.SX.unary(ca.OP_INV, b)
            # CasADi folds a * (1/b) back into a / b when it builds the product; the
            # same value as copysign(1/b, b) is not folded. c_postprocess prints
            # that marker as the plain reciprocal (exact: 1/b has the sign of b).
            recip[key[i]] = r if r.is_constant() else ca.SX.binary(ca.OP_COPYSIGN, r, b)
        return ca.SX.binary(ca.OP_MUL, a, recip[key[i]])

    out, _ = _replay(f, divide)
    outs = [ca.SX(f.sparsity_out(i), ca.vertcat(*o) if o else ca.SX(0, 1))
            for i, o in enumerate(out)]
    g = ca.Function(f.name(), f.sx_in(), outs, f.name_in(), f.name_out())
    if division_count(g) > len(first):
        raise RuntimeError(f"{f.name()}: the rewrite added divisions")
    return g


def division_count(f: ca.Function) -> int:
    return sum(1 for k in range(f.n_instructions()) if f.instruction_id(k) == ca.OP_DIV)
