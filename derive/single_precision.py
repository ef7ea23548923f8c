"""Single-precision C of the controller: CasADi's ``casadi_real='float'`` plus a rewrite.

CasADi 3.8.2 with ``casadi_real='float'`` declares every variable ``float`` but still
prints double literals (``2.*a006``, ``1.5707963267948966e+00``) and calls the double
math functions (``tan``, ``sqrt``, ``fabs`` in its helpers). On a Cortex-M4F each of
those is a software double operation. :func:`to_single_precision` rewrites the
generated text so that no double arithmetic remains:

- ``sin(`` ... ``fmax(`` -> ``sinf(`` ... ``fmaxf(`` (the C99 float versions),
- every floating literal gets the ``f`` suffix,
- the ``casadi_real`` macro becomes ``casadi_real_f32``, defined unconditionally as
  ``float``: CasADi's ``#ifndef casadi_real`` guard would otherwise let whichever
  header comes first decide the type of the other file's prototypes.

The functions are renamed with a ``_f32`` suffix *before* code generation
(:func:`float_functions`), so linking the float controller against code compiled for
the double one fails at link time instead of passing ``float*`` as ``double*``.

:func:`check_single_precision` rejects any output in which a double literal, a
double math call or the word ``double`` survived; the embedded tests compile the
result with ``-Wdouble-promotion -Werror`` as the independent check.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from pathlib import Path

import casadi as ca

from derive.c_postprocess import postprocess_c, postprocess_h

SUFFIX = "_f32"
FLOAT_OPTIONS = {"with_header": True, "casadi_real": "float"}

#: C99 <math.h> functions that have an f-suffixed float version.
MATH_FUNCTIONS = (
    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
    "asinh", "acosh", "atanh", "exp", "expm1", "log", "log1p", "log10", "sqrt", "cbrt",
    "fabs", "fmax", "fmin", "pow", "floor", "ceil", "fmod", "erf", "copysign", "hypot",
)
_MATH_CALL = re.compile(r"(?<![\w.])(" + "|".join(MATH_FUNCTIONS) + r")(\s*\()")
# A decimal floating literal not already suffixed and not part of an identifier or
# of a dotted version number: 2.  1.5e+00  .5  1e-3
_FLOAT_LITERAL = re.compile(
    r"(?<![\w.])((?:\d+\.\d*|\.\d+)(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")
_COMMENT_OR_STRING = re.compile(r'/\*.*?\*/|//[^\n]*|"(?:\\.|[^"\\])*"', re.S)
_REAL_GUARD = re.compile(r"#ifndef casadi_real\n#define casadi_real float\n#endif\n")


def float_functions(functions: Iterable[ca.Function]) -> tuple[ca.Function, ...]:
    """Copies of SX functions renamed ``<name>_f32``, same inputs, outputs and algorithm.

    Re-evaluating an SX function on its own symbolic inputs reproduces its graph node
    by node (no re-simplification), so the float C computes the same operations in the
    same order as the double C.
    """
    out = []
    for f in functions:
        if not f.is_a("SXFunction"):
            raise TypeError(f"{f.name()}: only SX functions can be copied for the float build")
        xs = f.sx_in()
        g = ca.Function(f.name() + SUFFIX, xs, f.call(xs), f.name_in(), f.name_out())
        if g.n_instructions() != f.n_instructions():
            raise RuntimeError(f"{f.name()}: the renamed copy has {g.n_instructions()} "
                               f"instructions, the original {f.n_instructions()}")
        out.append(g)
    return tuple(out)


def _rewrite_code(code: str) -> str:
    code = _MATH_CALL.sub(lambda m: m.group(1) + "f" + m.group(2), code)
    return _FLOAT_LITERAL.sub(lambda m: m.group(1) + "f", code)


def to_single_precision(text: str) -> str:
    """Rewrite CasADi ``casadi_real='float'`` output so no double arithmetic remains."""
    if not _REAL_GUARD.search(text):
        raise ValueError("no '#define casadi_real float' guard found: was the C generated "
                         "with casadi_real='float'?")
    text = _REAL_GUARD.sub("#define casadi_real_f32 float\n", text)
    text = re.sub(r"\bcasadi_real\b", "casadi_real_f32", text)
    # Rewrite code only; comments and string literals pass through untouched.
    pieces, pos = [], 0
    for m in _COMMENT_OR_STRING.finditer(text):
        pieces.append(_rewrite_code(text[pos:m.start()]))
        pieces.append(m.group(0))
        pos = m.end()
    pieces.append(_rewrite_code(text[pos:]))
    out = "".join(pieces)
    check_single_precision(out)
    return out


def check_single_precision(text: str) -> None:
    """Raise ``ValueError`` naming the first line that still has double arithmetic."""
    code = _COMMENT_OR_STRING.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)
    for no, line in enumerate(code.splitlines(), 1):
        if re.search(r"\bdouble\b", line):
            raise ValueError(f"line {no}: 'double' left in the float build: {line.strip()}")
        if _MATH_CALL.search(line):
            raise ValueError(f"line {no}: double math call left: {line.strip()}")
        if _FLOAT_LITERAL.search(line):
            raise ValueError(f"line {no}: unsuffixed floating literal left: {line.strip()}")


def write_float_c(out_dir: Path, stem: str, functions: Iterable[ca.Function],
                  stamp: str, **c_text: bool) -> tuple[str, str]:
    """Generate ``<stem>.c/.h`` in single precision into ``out_dir``; return the names.

    ``c_text``: the options of ``postprocess_c`` (derive/emission.py), as the double build.
    """
    cg = ca.CodeGenerator(f"{stem}.c", FLOAT_OPTIONS)
    for f in float_functions(functions):
        cg.add(f)
    cg.generate(str(out_dir) + os.sep)
    names = (f"{stem}.c", f"{stem}.h")
    fixes = (lambda text, h: postprocess_c(text, h, **c_text), postprocess_h)
    for name, fix in zip(names, fixes, strict=True):
        p = Path(out_dir) / name
        # Strict-flag fixes first: the float rewrite then covers the text they add.
        p.write_text(f"/* {stamp} Single precision: derive/single_precision.py. */\n"
                     + to_single_precision(fix(p.read_text(), names[1])))
    return names
