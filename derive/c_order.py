"""Evaluation order of a generated SX function body: the larger operand first.

CasADi prints an SX function's algorithm in its own depth-first order, one statement
per operation, and reuses the ``a`` variables of values that died. The derived law
is one basic block of about 1,500 operations whose temporaries outnumber the FPU's
registers many times over, so the order decides how many of them a compiler must
spill. :func:`larger_operand_first` reorders the statements the way Sethi and
Ullman evaluate an expression tree: depth first from each output in turn (the
outputs with the larger expressions first), and of an operation's operands the one
with the larger subexpression first (its temporaries die before the smaller one's
begin). Shared subexpressions are computed where they are first needed, inputs read
where they are first used. The outputs are taken largest first (the ones that carry
the reverse-mode sweep of d(alpha5)/dt), not in CasADi's output order, because that
measured fewer executed instructions on both Cortex-M builds of the law when the
compiler allocates the registers; for a body that derive/c_spill.py then allocates
explicitly, ``outputs="fewest_new"`` takes next the output that needs the fewest
statements not yet evaluated, which measured fewer spills in that allocation.

Only the order of the statements and the names of the temporaries change (names are
reassigned with CasADi's own reuse of dead variables); every statement is printed as
CasADi printed it, so each value is computed by the same operation on the same
operands and the C stays bit-identical to the serialized function. A body with a
statement of another form (an MX function's calls, loops, work vectors) is left as
it is.
"""

from __future__ import annotations

import re

# One statement per line, as CasADi 3.8.2 prints an SX algorithm.
_ASSIGN = re.compile(r"^  (a\d+)=(.*);$")
_OUTPUT = re.compile(r"^  if \(res\[\d+\]!=0\) res\[\d+\]\[\d+\]=(a\d+);$")
_DECLS = re.compile(r"^  (?:casadi_real|casadi_real_f32) a\d+(?:, a\d+)*;$")
_VAR = re.compile(r"\ba\d+\b")
_RETURN = "  return 0;"


def operands(expr: str, latest: dict[str, int]) -> tuple[str, list[int]]:
    """``expr`` with each variable ``a<k>`` as a format field {0}, {1}, ... (braces of
    the C escaped), and the statement indices ``latest`` gives those variables.

    Raises
    ------
    KeyError
        A variable read before any assignment (not an SX body).
    """
    names: list[int] = []

    def sub(m: re.Match) -> str:
        names.append(latest[m.group(0)])
        return "{" + str(len(names) - 1) + "}"

    return _VAR.sub(sub, expr.replace("{", "{{").replace("}", "}}")), names


def _parse(body: list[str]) -> list[tuple[str, str, list[int]]] | None:
    """(kind, text with operands as {0}, {1}, ..., operand statement indices), or None."""
    n_decl = 0
    while n_decl < len(body) and _DECLS.match(body[n_decl]):
        n_decl += 1
    if n_decl == 0 or not body or body[-1] != _RETURN:
        return None
    latest: dict[str, int] = {}
    out: list[tuple[str, str, list[int]]] = []
    for line in body[n_decl:-1]:
        m = _OUTPUT.match(line)
        if m:
            text, ops = operands(line, latest)
            out.append(("out", text, ops))
            continue
        m = _ASSIGN.match(line)
        if m is None:
            return None
        try:
            text, ops = operands(m.group(2), latest)
        except KeyError:  # a variable read before any assignment: not an SX body
            return None
        kind = "in" if m.group(2).startswith("arg[") else ("const" if not ops else "op")
        out.append((kind, text, ops))
        latest[m.group(1)] = len(out) - 1
    return out


#: The orders of the outputs :func:`_order` knows (see the module's docstring).
OUTPUT_ORDERS = ("largest", "fewest_new")


def _new_statements(stmts, root: int, done: set[int]) -> int:
    """How many statements not yet evaluated the output ``root`` needs."""
    seen, stack = set(), [root]
    while stack:
        k = stack.pop()
        if k not in done and k not in seen:
            seen.add(k)
            stack.extend(stmts[k][2])
    return len(seen)


def _order(stmts: list[tuple[str, str, list[int]]], outputs: str = "largest") -> list[int]:
    if outputs not in OUTPUT_ORDERS:
        raise ValueError(f"outputs={outputs!r}: must be one of {OUTPUT_ORDERS}")
    # Tree size of each value's expression (shared subexpressions counted per use):
    # the Sethi-Ullman need of an operand, up to ties.
    size = [0] * len(stmts)
    for k, (_, _, ops) in enumerate(stmts):
        size[k] = 1 + sum(size[x] for x in dict.fromkeys(ops))
    done: set[int] = set()
    order: list[int] = []
    # "largest": the outputs with the larger expressions first; "fewest_new": next the
    # output that needs the fewest statements not yet evaluated. Ties in CasADi's order.
    roots = [k for k, s in enumerate(stmts) if s[0] == "out"]
    roots.sort(key=lambda k: (-max((size[x] for x in stmts[k][2]), default=0), k))
    while roots:
        if outputs == "fewest_new":
            root = min(roots, key=lambda r: (_new_statements(stmts, r, done), r))
        else:
            root = roots[0]
        roots.remove(root)
        stack = [(root, False)]
        while stack:
            k, expanded = stack.pop()
            if k in done:
                continue
            if expanded:
                done.add(k)
                order.append(k)
                continue
            stack.append((k, True))
            # Pushed smallest first, so the largest operand is evaluated first; ties
            # in the order CasADi wrote them.
            ops = [x for x in dict.fromkeys(stmts[k][2]) if x not in done]
            for x in sorted(ops, key=lambda x: (size[x], -x)):
                stack.append((x, False))
    if len(order) != len(stmts):  # a value no output needs: not a CasADi SX body
        raise ValueError("a statement that no output needs")
    return order


def _print(stmts: list[tuple[str, str, list[int]]], order: list[int],
           decl_type: str) -> list[str]:
    last_use: dict[int, int] = {}
    for i, k in enumerate(order):
        for x in stmts[k][2]:
            last_use[x] = i
    free: list[int] = []
    var: dict[int, int] = {}
    n_vars = 0
    lines = []
    for i, k in enumerate(order):
        kind, text, ops = stmts[k]
        rendered = text.format(*[f"@{var[x]}" for x in ops])
        # CasADi's live variables: a value's variable is free once its last user ran.
        for x in dict.fromkeys(ops):
            if last_use[x] == i:
                free.append(var[x])
        if kind == "out":
            lines.append(rendered)
            continue
        if free:
            var[k] = free.pop()
        else:
            var[k] = n_vars
            n_vars += 1
        lines.append(f"  @{var[k]}={rendered};")
    width = max(3, len(str(max(n_vars - 1, 0))))
    names = [f"a{j:0{width}d}" for j in range(n_vars)]
    lines = [re.sub(r"@(\d+)", lambda m: names[int(m.group(1))], line) for line in lines]
    decls = [f"  {decl_type} " + ", ".join(names[j:j + 12]) + ";"
             for j in range(0, len(names), 12)]
    return decls + lines + [_RETURN]


def reorder_body(body: list[str], outputs: str = "largest") -> list[str]:
    """One function body in larger-operand-first order, or unchanged (see above)."""
    stmts = _parse(body)
    if stmts is None or not any(s[0] == "out" for s in stmts):
        return body
    decl_type = body[0].split()[0]
    return _print(stmts, _order(stmts, outputs), decl_type)


def larger_operand_first(lines: list[str], functions: list[tuple[int, int, object]],
                         outputs: str = "largest") -> list[str]:
    """The C lines with every SX function body reordered; ``functions`` as
    ``c_postprocess._split_functions`` finds them (first line, last line, match);
    ``outputs``: the order of the outputs (one of ``OUTPUT_ORDERS``)."""
    out, pos = [], 0
    for first, last, _m in functions:
        out += lines[pos:first + 1]
        if first == last:
            pos = first + 1
            continue
        out += reorder_body(lines[first + 1:last], outputs)
        pos = last
    return out + lines[pos:]
