"""Shared reciprocals: ``a / b`` for a divisor ``b`` used more than once becomes ``a * (1/b)``.

The controller's CSE'd graph divides more than a hundred times by a few dozen distinct
divisors (R, cos(theta), the path factor 1 - curv d, delta2, ...; the divisions one
step executes on the MCU, per emission pass, are in docs/embedded-cost.md). A
floating-point division is
14 cycles on a Cortex-M4F (``vdiv.f32``) and about 30 on a Cortex-M7 in double
(``vdiv.f64``), a multiplication one to three, so computing each repeated divisor's
reciprocal once and multiplying is the cheapest big saving the law has on an MCU.
Division by a constant becomes multiplication by its reciprocal (folded at code
generation) whatever the count.

The rewrite is a pass over the SX algorithm of the derived function, before code
generation (derive/emission.py; on for the committed generated/): the serialized
CasADi function, the C (host, Python runtime, MCU) and the compiled rollout all carry
the same rewritten graph, so they stay bit-identical with each other. Against the
unrewritten law each rewritten division rounds twice instead of once (about one unit
in the last place more); the tests against the SymPy expressions hold at their
tolerance, and so does every simulation and robustness test.
"""

from __future__ import annotations

from collections import Counter

import casadi as ca

from derive.sx_replay import count, rebuild, replay


def share_reciprocals(f: ca.Function) -> ca.Function:
    """``f`` with every repeated or constant divisor's reciprocal computed once.

    Same name, inputs, outputs; the other instructions are rebuilt in order.
    """
    if not f.is_a("SXFunction"):
        raise TypeError(f"{f.name()}: only SX functions can be rewritten")
    if count(f, ca.OP_COPYSIGN):
        raise ValueError(f"{f.name()} uses copysign, the marker of a shared reciprocal")
    _, read = replay(f)
    # The divisor of every division, by instruction, identified by its node in the
    # first replay (kept alive in `read`).
    divisor = {k: read[k][1] for k in range(f.n_instructions())
               if f.instruction_id(k) == ca.OP_DIV}
    key = {k: b.element_hash() for k, b in divisor.items()}
    uses = Counter(key.values())
    shared = {k for k, h in key.items() if uses[h] > 1 or divisor[k].is_constant()}
    recip: dict[int, ca.SX] = {}

    def divide(k: int, op: int, args: list[ca.SX]) -> ca.SX | None:
        if op != ca.OP_DIV or k not in shared:
            return None
        a, b = args
        if key[k] not in recip:
            r = ca.SX.unary(ca.OP_INV, b)
            # CasADi folds a * (1/b) back into a / b when it builds the product; the
            # same value as copysign(1/b, b) is not folded. c_postprocess prints
            # that marker as the plain reciprocal (exact: 1/b has the sign of b).
            recip[key[k]] = r if r.is_constant() else ca.SX.binary(ca.OP_COPYSIGN, r, b)
        return ca.SX.binary(ca.OP_MUL, a, recip[key[k]])

    out, _ = replay(f, divide)
    g = rebuild(f, out)
    if division_count(g) > len(key):
        raise RuntimeError(f"{f.name()}: the rewrite added divisions")
    return g


def division_count(f: ca.Function) -> int:
    return count(f, ca.OP_DIV)
