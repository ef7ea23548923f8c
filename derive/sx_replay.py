"""Rebuild an SX function instruction by instruction, with hooks that rewrite some of them.

The emission passes (derive/reciprocals.py, derive/trig.py) change how a derived
function computes a value without changing the value's definition: they replay the
function's algorithm in its own order and let a hook build the result of the
instructions they rewrite. Every other instruction is rebuilt as it was, so the
rewritten function is the original operation for operation elsewhere.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca

#: ``hook(k, op, args)`` builds the result of instruction k (op, argument nodes), or
#: returns None to rebuild it unchanged.
Hook = Callable[[int, int, list[ca.SX]], "ca.SX | None"]


def replay(f: ca.Function, hook: Hook | None = None) -> tuple[list[list[ca.SX]], list]:
    """The outputs of SX function ``f`` rebuilt, and the argument nodes of every instruction.

    Returns (the output nonzeros per output, for every instruction the list of the
    nodes it read: empty for inputs and constants). The nodes stay alive in the
    returned lists, so their ``element_hash`` identifies them.
    """
    if not f.is_a("SXFunction"):
        raise TypeError(f"{f.name()}: only SX functions can be replayed")
    xs = f.sx_in()
    out = [[ca.SX(0)] * f.nnz_out(i) for i in range(f.n_out())]
    work: dict[int, ca.SX] = {}
    read: list[list[ca.SX]] = []
    for k in range(f.n_instructions()):
        op, args, res = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        a: list[ca.SX] = []
        if op == ca.OP_INPUT:
            node = xs[args[0]].nz[args[1]]
        elif op == ca.OP_OUTPUT:
            out[res[0]][res[1]] = work[args[0]]
            read.append([work[args[0]]])
            continue
        elif op == ca.OP_CONST:
            node = ca.SX(f.instruction_constant(k))
        elif len(args) in (1, 2):
            a = [work[i] for i in args]
            node = hook(k, op, a) if hook is not None else None
            if node is None:
                node = ca.SX.unary(op, a[0]) if len(a) == 1 else ca.SX.binary(op, *a)
        else:
            raise NotImplementedError(f"{f.name()}: instruction {k} (op {op}) has "
                                      f"{len(args)} arguments")
        work[res[0]] = node
        read.append(a)
    return out, read


def rebuild(f: ca.Function, out: list[list[ca.SX]]) -> ca.Function:
    """A function with ``f``'s name, inputs and output sparsity computing ``out``."""
    outs = [ca.SX(f.sparsity_out(i), ca.vertcat(*o) if o else ca.SX(0, 1))
            for i, o in enumerate(out)]
    return ca.Function(f.name(), f.sx_in(), outs, f.name_in(), f.name_out())


def count(f: ca.Function, op: int) -> int:
    """How many instructions of ``f`` are ``op``."""
    return sum(1 for k in range(f.n_instructions()) if f.instruction_id(k) == op)
