"""Explicit spills: the register allocation of a long SX function body done in the C.

The derived law is one basic block of about 1,500 operations, and its d(alpha5)/dt by
reverse-mode AD keeps a few hundred values live against the 16 double registers of a
Cortex-M7's FPU. GCC then spills on its own: on that target its spill area is larger
than a ``vldr``/``vstr`` offset reaches (1,020 bytes), so most far accesses cost an
``add`` as well, and its choice of what to spill is worse than the furthest-next-use
rule. :func:`explicit_spills` makes the allocation in the C text instead:

- the body keeps at most ``registers`` values in scalar variables (``registers // 2``
  across a libm call, the callee-saved half of the FPU's registers), evicting the value
  whose next use is furthest (Belady's rule), in the statement order it is given (the
  larger-operand-first order of derive/c_order.py);
- an evicted value that is used again is stored once into a ``volatile`` slot of a
  local array and read back where it is needed; an evicted input is read again from
  its argument (through a ``volatile`` lvalue, so the compiler does not merge the reads
  into one long-lived value);
- the array is addressed through a base pointer per window of 127 slots, each read
  once from a ``volatile`` pointer variable: the compiler cannot fold the base back
  into the stack pointer, so every slot of a window is one base register plus an
  offset that a single ``vldr``/``vstr`` reaches;
- constants get their own variables (the compiler propagates them as it likes).

Every operation is printed as it was, on the same operands: a value stored to and read
back from a slot is the same value, so the C stays bit-identical to the serialized
function (tests/test_emission.py compares them). The pass reads the body as
``c_postprocess.hoist_pointer_tests`` writes it (``a1=arg_0[3];``, ``res_2[0]=a1;``);
a body of another form, or one that fits in ``registers`` without spilling, is left
as it is. What it saves on each target: docs/embedded-cost.md (``make mcu-levers``).
"""

from __future__ import annotations

import re

from derive.c_order import operands

_ASSIGN = re.compile(r"^  (a\d+)=(.*);$")
_INPUT = re.compile(r"^arg_(\d+)\[(\d+)\]$")
_OUTPUT = re.compile(r"^  (res_\d+\[\d+\])=(a\d+);$")
_DECLS = re.compile(r"^  (casadi_real|casadi_real_f32) a\d+(?:, a\d+)*;$")
_POINTERS = re.compile(r"^  (?:const )?(?:casadi_real|casadi_real_f32) "
                       r"(?:\*arg_\d+ = |res_sink\[|\*res_\d+ = )")
# A call the compiler makes to a function (libm): what the callee may clobber. The
# scalar helpers are static one-liners it inlines, sqrt an instruction.
_CALL = re.compile(r"\b(?!casadi_)(?!sqrt\()[A-Za-z_]\w*\(")
_RETURN = "  return 0;"
#: Slots a base pointer reaches with a vldr/vstr offset (8-byte slots, +-1020 bytes).
WINDOW = 127
_NEVER = 1 << 60


def _parse(body: list[str]):
    """(decl type, pointer lines, statements) or None; a statement is (kind, payload,
    operand statement indices) with kind in, const, op, out."""
    n = 0
    while n < len(body) and _DECLS.match(body[n]):
        n += 1
    if n == 0 or body[-1] != _RETURN:
        return None
    decl_type = _DECLS.match(body[0]).group(1)
    m = n
    while m < len(body) and _POINTERS.match(body[m]):
        m += 1
    latest: dict[str, int] = {}
    stmts: list[tuple[str, str, list[int]]] = []
    try:
        for line in body[m:-1]:
            mo = _OUTPUT.match(line)
            if mo:
                stmts.append(("out", mo.group(1), [latest[mo.group(2)]]))
                continue
            ma = _ASSIGN.match(line)
            if ma is None:
                return None
            expr = ma.group(2)
            if _INPUT.match(expr):
                stmts.append(("in", expr, []))
            else:
                text, ops = operands(expr, latest)
                stmts.append(("op" if ops else "const", text, ops))
            latest[ma.group(1)] = len(stmts) - 1
    except KeyError:  # a variable read before any assignment
        return None
    return decl_type, body[n:m], stmts


class _Allocator:
    """Belady's furthest-next-use allocation of one statement list."""

    def __init__(self, stmts, registers: int):
        self.stmts, self.registers = stmts, registers
        self.uses: dict[int, list[int]] = {}
        for i, (_, _, ops) in enumerate(stmts):
            for x in dict.fromkeys(ops):
                self.uses.setdefault(x, []).append(i)
        self.ptr: dict[int, int] = {}
        self.reg: dict[int, int] = {}                 # value -> variable
        self.free = list(range(registers))[::-1]
        self.slot: dict[int, int] = {}                # value -> spill slot
        self.free_slots: list[int] = []
        self.n_slots = 0
        self.consts: dict[int, str] = {}
        self.lines: list[str] = []

    def next_use(self, x: int, i: int) -> int:
        u, p = self.uses.get(x, []), self.ptr.get(x, 0)
        while p < len(u) and u[p] < i:
            p += 1
        self.ptr[x] = p
        return u[p] if p < len(u) else _NEVER

    def evict(self, i: int, keep: set[int]) -> None:
        v = max((x for x in self.reg if x not in keep), key=lambda x: (self.next_use(x, i), -x))
        j = self.reg.pop(v)
        if (self.next_use(v, i) < _NEVER and v not in self.slot
                and self.stmts[v][0] != "in"):
            if self.free_slots:
                s = self.free_slots.pop()
            else:
                s, self.n_slots = self.n_slots, self.n_slots + 1
            self.slot[v] = s
            self.lines.append(f"  {_slot(s)}=a{j};")
        self.free.append(j)

    def ensure(self, x: int, i: int, keep: set[int], decl_type: str) -> None:
        if x in self.reg:
            return
        if not self.free:
            self.evict(i, keep)
        j = self.free.pop()
        self.reg[x] = j
        kind, payload, _ = self.stmts[x]
        if kind == "in":
            m = _INPUT.match(payload)
            self.lines.append(f"  a{j}=((const volatile {decl_type}*)arg_{m.group(1)})"
                              f"[{m.group(2)}];")
        else:
            self.lines.append(f"  a{j}={_slot(self.slot[x])};")

    def release_dead(self, i: int) -> None:
        for x in [x for x in self.reg if self.next_use(x, i) == _NEVER]:
            self.free.append(self.reg.pop(x))
        for x in [x for x in self.slot if self.next_use(x, i) == _NEVER]:
            self.free_slots.append(self.slot.pop(x))
        # The lowest free slot first: the busy slots stay in the first windows.
        self.free_slots.sort(reverse=True)

    def run(self, decl_type: str) -> None:
        for i, (kind, payload, ops) in enumerate(self.stmts):
            if kind == "const":
                self.consts[i] = f"c{len(self.consts)}"
                continue
            if kind == "in":
                continue  # read where it is used
            live_ops = [x for x in dict.fromkeys(ops) if x not in self.consts]
            for x in live_ops:
                self.ensure(x, i, set(live_ops), decl_type)
            if kind == "out":
                src = self.consts.get(ops[0]) or f"a{self.reg[ops[0]]}"
                self.lines.append(f"  {payload}={src};")
                self.release_dead(i + 1)
                continue
            names = [self.consts[x] if x in self.consts else f"a{self.reg[x]}" for x in ops]
            rendered = payload.format(*names)
            self.release_dead(i + 1)
            if _CALL.search(payload):
                while len(self.reg) > self.registers // 2:
                    self.evict(i + 1, set())
            if not self.free:
                self.evict(i + 1, set())
            j = self.free.pop()
            self.reg[i] = j
            self.lines.append(f"  a{j}={rendered};")


def _slot(s: int) -> str:
    return f"spill{s // WINDOW}[{s % WINDOW}]"


def spill_body(body: list[str], registers: int) -> list[str]:
    """One function body with explicit spills, or unchanged (see above)."""
    parsed = _parse(body)
    if parsed is None:
        return body
    decl_type, pointers, stmts = parsed
    alloc = _Allocator(stmts, registers)
    alloc.run(decl_type)
    if alloc.n_slots == 0:
        return body
    names = [f"a{j}" for j in range(registers)]
    consts = sorted(alloc.consts.items(), key=lambda kv: int(kv[1][1:]))
    decls = [f"  {decl_type} " + ", ".join(names) + ";"]
    decls += [f"  {decl_type} " + ", ".join(c for _, c in consts[k:k + 12]) + ";"
              for k in range(0, len(consts), 12)]
    decls.append(f"  volatile {decl_type} spill[{alloc.n_slots}];")
    windows = range((alloc.n_slots + WINDOW - 1) // WINDOW)
    # Read once from a volatile pointer: a base the compiler cannot fold into sp.
    decls += [f"  volatile {decl_type} *volatile spill{w}_base = spill + {w * WINDOW};"
              for w in windows]
    decls += [f"  volatile {decl_type} *spill{w} = spill{w}_base;" for w in windows]
    init = [f"  {c}={stmts[k][1]};" for k, c in consts]
    return decls + pointers + init + alloc.lines + [_RETURN]


def explicit_spills(lines: list[str], functions: list[tuple[int, int, object]],
                    registers: int) -> list[str]:
    """The C lines with every hoisted SX function body spilled explicitly;
    ``functions`` as ``c_postprocess._split_functions`` finds them."""
    if registers < 4:
        raise ValueError(f"explicit_spills: registers={registers}: need at least 4")
    out, pos = [], 0
    for first, last, _m in functions:
        out += lines[pos:first + 1]
        if first == last:
            pos = first + 1
            continue
        out += spill_body(lines[first + 1:last], registers)
        pos = last
    return out + lines[pos:]
