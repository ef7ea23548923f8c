"""Shared trigonometry: ``tan(x)`` becomes ``sin(x) / cos(x)`` where the law also needs ``cos(x)``.

The derived law takes the tangent and the cosine of each of its angles (theta, beta
and the argument pi d / (2 R) of h(d)), and the sine of some. On a Cortex-M a
libm call is tens of instructions (newlib's double ``tan`` about 60 on a Cortex-M7,
``sin`` about 30, ``cos`` about 37); once the cosine is computed, the tangent costs
one more ``sin`` and one division (a multiplication once the reciprocal of cos(x)
is shared, derive/reciprocals.py), and a ``sin`` that the law already needs is free.

The identity tan = sin / cos holds wherever tan is defined; the value rounds
differently (the quotient of two correctly rounded libm results, about one unit
in the last place more than libm's tan). Like the shared reciprocals it is a
pass over the SX algorithm before code generation, so the serialized functions,
the C and the compiled rollout carry the same rewritten graph and stay
bit-identical with each other.
"""

from __future__ import annotations

import casadi as ca

from derive.sx_replay import count, rebuild, replay


def share_trig(f: ca.Function) -> ca.Function:
    """``f`` with ``tan(x)`` computed as ``sin(x) / cos(x)`` for every x whose cos ``f`` needs.

    Same name, inputs, outputs; sin(x) and cos(x) are each computed once.
    """
    if not f.is_a("SXFunction"):
        raise TypeError(f"{f.name()}: only SX functions can be rewritten")
    _, read = replay(f)
    ops = [f.instruction_id(k) for k in range(f.n_instructions())]
    # Angles, by their node in the first replay (kept alive in `read`).
    cos_of = {read[k][0].element_hash() for k, op in enumerate(ops) if op == ca.OP_COS}
    rewrite = {k for k, op in enumerate(ops)
               if op == ca.OP_TAN and read[k][0].element_hash() in cos_of}
    # In the second replay: one sin and one cos node per angle node.
    made: dict[tuple[int, int], ca.SX] = {}

    def trig(op: int, x: ca.SX) -> ca.SX:
        key = (op, x.element_hash())
        if key not in made:
            made[key] = ca.SX.unary(op, x)
        return made[key]

    def hook(k: int, op: int, args: list[ca.SX]) -> ca.SX | None:
        if op in (ca.OP_SIN, ca.OP_COS):
            return trig(op, args[0])
        if k in rewrite:
            return ca.SX.binary(ca.OP_DIV, trig(ca.OP_SIN, args[0]), trig(ca.OP_COS, args[0]))
        return None

    out, _ = replay(f, hook)
    g = rebuild(f, out)
    if count(g, ca.OP_TAN) != count(f, ca.OP_TAN) - len(rewrite):
        raise RuntimeError(f"{f.name()}: the trigonometry rewrite lost track of a tan")
    return g


def libm_calls(f: ca.Function) -> dict[str, int]:
    """How many of each libm call the C of ``f`` makes (sqrt is an FPU instruction)."""
    names = {ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_TANH: "tanh",
             ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_ATAN: "atan", ca.OP_ASIN: "asin",
             ca.OP_ACOS: "acos", ca.OP_SINH: "sinh", ca.OP_COSH: "cosh", ca.OP_POW: "pow",
             ca.OP_ATAN2: "atan2"}
    return {name: n for op, name in names.items() if (n := count(f, op))}
