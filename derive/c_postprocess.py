"""Make CasADi's C output compile under any strict flags, without per-file options.

CasADi 3.8.2 writes C that fails ``-std=c99 -Wall -Wextra -Werror -pedantic
-Wmissing-prototypes``: its calling convention passes ``iw``, ``w`` and ``mem``
to functions that do not use them, its helpers (``casadi_sq``, ``casadi_fmax``,
...) are exported non-static symbols without prototypes, the ``.c`` does not
include its own header (so no exported function has a previous prototype), and
the header has no include guard. Firmware projects compile vendored files with
their own flags, so :func:`postprocess_c` and :func:`postprocess_h` fix the text:

- every parameter a function body does not use is marked ``(void)name;``;
- the helpers become ``static`` (and are dropped where nothing calls them);
- ``casadi_fmax``/``casadi_fmin`` become comparisons, ``x > y ? x : y``: on a
  Cortex-M4F newlib's ``fmaxf`` is a call through ``__fpclassifyf`` (about 5 % of
  a controller step). For finite arguments the result is the same value;
  they differ only for a NaN argument, where C99's fmax returns the other
  argument and the comparison returns ``y`` (the callers check every output for
  NaN either way);
- the ``.c`` includes its header right after the type macros, and stops with ``#error``
  under ``-ffast-math`` / ``-ffinite-math-only`` (as ``embedded/nhtrack.c`` does: the
  callers' NaN checks of the outputs need IEEE semantics in the law too);
- the marker ``r=copysign(r,b);`` of a shared reciprocal (derive/reciprocals.py) is
  printed as the reciprocal itself (the same value);
- the header gets an include guard;
- the statements of an SX function body are put in the larger-operand-first
  evaluation order of derive/c_order.py (fewer spills; the same statements);
- in the body of an SX function, CasADi tests the argument (or result) pointer for
  NULL at every entry it reads (or writes): ``a=arg[5]? arg[5][23] : 0;``,
  ``if (res[3]!=0) res[3][9]=a;``. :func:`hoist_pointer_tests` tests each pointer
  once at the top (a NULL argument reads from a static array of zeros, a NULL
  result writes into a local scratch array), the same values written to the same
  places: a test and a branch less per entry (on a Cortex-M also a less fragmented
  basic block for the register allocator).

The rewrite is textual and deterministic, so ``generated/`` stays a golden file;
it applies to the double and (before the float rewrite of
``derive/single_precision.py``) the float build alike.
"""

from __future__ import annotations

import re

from derive import c_order, c_spill

#: Canonical bodies of CasADi's scalar helpers: ``x > y ? x : y`` instead of ``fmax``.
HELPERS = {
    "casadi_sq": "static casadi_real casadi_sq(casadi_real x) { return x*x; }",
    "casadi_fabs": "static casadi_real casadi_fabs(casadi_real x) { return fabs(x); }",
    "casadi_fmax": "static casadi_real casadi_fmax(casadi_real x, casadi_real y) "
                   "{ return x>y ? x : y; }",
    "casadi_fmin": "static casadi_real casadi_fmin(casadi_real x, casadi_real y) "
                   "{ return x<y ? x : y; }",
}

# A top-level function definition: return type, name, parameter list, then either
# "{" ending the line (body up to the next line that is exactly "}") or a one-line body.
_DEF = re.compile(r"^(?P<head>[A-Za-z_][\w \*]*?[ \*])(?P<name>[A-Za-z_]\w*)"
                  r"\((?P<params>[^()]*)\)\s*\{(?P<rest>.*)$")
_IDENT = re.compile(r"[A-Za-z_]\w*")
# A declaration at the top of a body: "  casadi_real a0, *w1=w+3;" (no call, no brace;
# derive/c_spill.py's "  volatile casadi_real spill[9];" too).
_DECL = re.compile(
    r"^\s+(?:const\s+|volatile\s+)?(?:casadi_real|casadi_int|casadi_real_f32|int)\b"
    r"[^(){}]*;\s*$")
_INSERT_INCLUDE_BEFORE = "/* Add prefix to internal symbols */\n"
#: GCC and clang define __FINITE_MATH_ONLY__ as 0 by default, 1 under the flags.
_NO_FAST_MATH = ("#if defined(__FAST_MATH__) || (defined(__FINITE_MATH_ONLY__) && "
                 "__FINITE_MATH_ONLY__)\n"
                 '#error "{c_file} must not be compiled with -ffast-math or '
                 "-ffinite-math-only: the NaN and overflow checks of its outputs need IEEE "
                 'arithmetic"\n'
                 "#endif\n")


def _param_names(params: str) -> list[str]:
    if params.strip() in ("", "void"):
        return []
    names = []
    for p in params.split(","):
        idents = _IDENT.findall(p)
        if idents:
            names.append(idents[-1])
    return names


def _split_functions(lines: list[str]) -> list[tuple[int, int, re.Match]]:
    """(first line, last line, match) of every top-level function definition."""
    out, i = [], 0
    while i < len(lines):
        m = _DEF.match(lines[i])
        if m is None:
            i += 1
            continue
        if m.group("rest").strip():  # one-line body: "{ return x*x;}"
            out.append((i, i, m))
            i += 1
            continue
        j = i + 1
        while j < len(lines) and lines[j] != "}":
            j += 1
        if j == len(lines):
            raise ValueError(f"line {i + 1}: no closing brace for {m.group('name')}")
        out.append((i, j, m))
        i = j + 1
    return out


def _mark_unused(lines: list[str]) -> list[str]:
    out, pos = [], 0
    for first, last, m in _split_functions(lines):
        out += lines[pos:first]
        if first == last:
            body_idents = set(_IDENT.findall(m.group("rest")))
            unused = [p for p in _param_names(m.group("params")) if p not in body_idents]
            if unused:
                raise ValueError(f"one-line function {m.group('name')} has unused parameters "
                                 f"{unused}: not handled")
            out.append(lines[first])
        else:
            body = lines[first + 1:last]
            body_idents = set(_IDENT.findall("\n".join(body)))
            unused = [p for p in _param_names(m.group("params")) if p not in body_idents]
            # After the leading declarations, so C90-style -Wdeclaration-after-statement
            # holds too.
            n_decl = 0
            while n_decl < len(body) and _DECL.match(body[n_decl]):
                n_decl += 1
            out.append(lines[first])
            out += body[:n_decl] + [f"  (void){p};" for p in unused] + body[n_decl:]
            out.append(lines[last])
        pos = last + 1
    return out + lines[pos:]


def _make_helpers_static(lines: list[str]) -> list[str]:
    """Helpers (non-exported casadi_* definitions) static; unused ones dropped."""
    text = "\n".join(lines)
    out, pos = [], 0
    for first, last, m in _split_functions(lines):
        name, head = m.group("name"), m.group("head")
        out += lines[pos:first]
        pos = last + 1
        if head.startswith(("static", "CASADI_SYMBOL_EXPORT")) or not name.startswith("casadi_"):
            out += lines[first:last + 1]
            continue
        calls = len(re.findall(rf"\b{name}\(", text)) - 1
        if calls == 0:
            continue  # e.g. a helper only the other function of the file needed
        if name in HELPERS:
            out.append(HELPERS[name])
        else:
            out.append("static " + lines[first])
            out += lines[first + 1:last + 1]
    return out + lines[pos:]


# derive/reciprocals.py marks a shared reciprocal r = 1/b as copysign(r, b), the same
# value (CasADi would fold a plain a * (1/b) back into a / b): print it as r.
_RECIPROCAL_MARKER = re.compile(r"^( *)(\w+)=copysign\((\w+),(\w+)\);\n", re.M)


def _unmark_reciprocals(text: str) -> str:
    def plain(m: re.Match) -> str:
        indent, dst, src = m.group(1), m.group(2), m.group(3)
        return "" if dst == src else f"{indent}{dst}={src};\n"

    text = _RECIPROCAL_MARKER.sub(plain, text)
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    if re.search(r"\bcopysign\(", code):
        raise ValueError("a copysign call that is not a shared-reciprocal marker")
    return text


_ARG_READ = re.compile(r"^  (a\d+)=arg\[(\d+)\]\? arg\[\2\]\[(\d+)\] : 0;$")
_RES_WRITE = re.compile(r"^  if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=(a\d+);$")
_ZERO_ARGS = "casadi_zero_args"


def _hoist_in_body(body: list[str]) -> tuple[list[str], int]:
    """One function body with its pointer tests hoisted; returns it and the zeros needed."""
    reads = [m for m in map(_ARG_READ.match, body) if m]
    writes = [m for m in map(_RES_WRITE.match, body) if m]
    if not reads and not writes:
        return body, 0
    text = "\n".join(body)
    if re.search(r"\b(arg|res)_\d+\b", text):
        raise ValueError("a body already uses arg_N/res_N names: cannot hoist its pointers")
    n_decl = 0
    while n_decl < len(body) and _DECL.match(body[n_decl]):
        n_decl += 1
    ins = sorted({int(m.group(2)) for m in reads})
    outs = sorted({int(m.group(1)) for m in writes})
    n_zero = max((int(m.group(3)) + 1 for m in reads), default=0)
    n_sink = max((int(m.group(2)) + 1 for m in writes), default=0)
    decl = [f"  const casadi_real *arg_{i} = arg[{i}] ? arg[{i}] : {_ZERO_ARGS};" for i in ins]
    if outs:
        decl.append(f"  casadi_real res_sink[{n_sink}];")
        decl += [f"  casadi_real *res_{i} = res[{i}] ? res[{i}] : res_sink;" for i in outs]
    new = []
    for line in body[n_decl:]:
        m = _ARG_READ.match(line)
        if m:
            new.append(f"  {m.group(1)}=arg_{m.group(2)}[{m.group(3)}];")
            continue
        m = _RES_WRITE.match(line)
        if m:
            new.append(f"  res_{m.group(1)}[{m.group(2)}]={m.group(3)};")
            continue
        new.append(line)
    return body[:n_decl] + decl + new, n_zero


def hoist_pointer_tests(text: str) -> str:
    """Test each argument and result pointer of an SX function body once (see above)."""
    lines = text.split("\n")
    out, pos, n_zero = [], 0, 0
    for first, last, _m in _split_functions(lines):
        out += lines[pos:first + 1]
        if first == last:  # a one-line helper
            pos = first + 1
            continue
        body, nz = _hoist_in_body(lines[first + 1:last])
        n_zero = max(n_zero, nz)
        out += body
        pos = last
    out += lines[pos:]
    text = "\n".join(out)
    if n_zero:
        if _INSERT_INCLUDE_BEFORE not in text:
            raise ValueError("CasADi C layout changed: no 'Add prefix to internal symbols' "
                             "comment")
        zeros = (f"/* What a NULL argument reads (CasADi's convention: all zeros). */\n"
                 f"static const casadi_real {_ZERO_ARGS}[{n_zero}] = {{0}};\n\n")
        # After the prefix macros and the type definitions: before the first function.
        first = _split_functions(text.split("\n"))[0][0]
        lines = text.split("\n")
        # Keep a comment block that belongs to the first function above it.
        while first > 0 and lines[first - 1].strip().startswith(("/*", "*")):
            first -= 1
        text = "\n".join(lines[:first]) + "\n" + zeros + "\n".join(lines[first:])
    return text


def postprocess_c(text: str, header: str, *, hoist: bool = True,
                  larger_operand_first: bool = True, spill_registers: int | None = None) -> str:
    """The CasADi ``.c`` text made strict-clean; ``header`` is its own header's file name.

    ``hoist``: test each pointer of an SX function once (:func:`hoist_pointer_tests`);
    ``larger_operand_first``: SX function bodies in that evaluation order
    (derive/c_order.py); ``spill_registers``: with ``hoist``, the SX function bodies
    allocated to that many scalar variables with explicit spills (derive/c_spill.py),
    None for no such pass.
    """
    text = _unmark_reciprocals(text)
    if larger_operand_first:
        lines = text.split("\n")
        outputs = "largest" if spill_registers is None else "fewest_new"
        text = "\n".join(c_order.larger_operand_first(lines, _split_functions(lines),
                                                      outputs))
    if hoist:
        text = hoist_pointer_tests(text)
    if spill_registers is not None:
        if not hoist:
            raise ValueError("spill_registers needs hoist=True (derive/c_spill.py reads the "
                             "hoisted bodies)")
        lines = text.split("\n")
        text = "\n".join(c_spill.explicit_spills(lines, _split_functions(lines),
                                                 spill_registers))
    if _INSERT_INCLUDE_BEFORE not in text:
        raise ValueError("CasADi C layout changed: no 'Add prefix to internal symbols' comment")
    c_file = header[:-2] + ".c" if header.endswith(".h") else header
    text = text.replace(_INSERT_INCLUDE_BEFORE,
                        _NO_FAST_MATH.format(c_file=c_file) + f'\n#include "{header}"\n\n'
                        + _INSERT_INCLUDE_BEFORE, 1)
    lines = _make_helpers_static(text.split("\n"))
    lines = _mark_unused(lines)
    # Collapse the blank lines a dropped helper leaves behind.
    return re.sub(r"\n{3,}", "\n\n", "\n".join(lines))


def include_guard(header: str) -> str:
    return re.sub(r"[^0-9A-Za-z]", "_", header).upper() + "_INCLUDED"


def postprocess_h(text: str, header: str) -> str:
    """The CasADi header with an include guard (after CasADi's leading comment)."""
    guard = include_guard(header)
    m = re.search(r"\*/\n", text)
    if m is None or "#ifdef __cplusplus" not in text:
        raise ValueError("CasADi header layout changed: no leading comment")
    body = text[m.end():]
    return (text[:m.end()] + f"#ifndef {guard}\n#define {guard}\n\n" + body.rstrip("\n")
            + f"\n\n#endif /* {guard} */\n")
