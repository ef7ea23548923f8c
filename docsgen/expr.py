"""The value of a marker: a small expression over a results document, and its format.

An expression is a Python expression restricted to what a number in a document needs:

- names and attributes walk the JSON: ``final.d``, ``integrator.steps``;
- subscripts take list indices and keys that are not identifiers:
  ``laws['k_b = 1']['rtol=1e-10'].d_mm``, ``rows[0]``; ``_`` is the whole document
  (``_['rollout_continuous_1e-4_steps_per_s']``);
- arithmetic ``+ - * / **`` and unary minus on numbers: ``final.d*1e3``,
  ``rk4.wall_s/cvodes.wall_s``;
- the functions ``abs``, ``min``, ``max``, ``len``, ``sum`` and ``one(list, key=value,
  ...)``, the single element of a list of objects whose fields have those values
  (``one(rows, scenario='circle', controller='nmpc').d_rms_late``);
- numbers and strings as constants.

Nothing else is evaluated (no calls of other functions, no imports, no comprehension):
:func:`evaluate` raises :class:`ExprError` naming what it met.

A format is a Python format specification (``.7f``, ``.3g``, ``,d``, ``.2e``) with the
exponent written as a reader writes it (``2.58e-06`` -> ``2.58e-6``, ``1.75e+06`` ->
``1.75e6``), or one of :data:`NAMED_FORMATS`.
"""

from __future__ import annotations

import ast
import math
import operator
import re
from collections.abc import Mapping, Sequence
from typing import Any


class ExprError(ValueError):
    """An expression or format that cannot be evaluated on its source."""


_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: operator.pow}


def _one(items, **fields):
    """The single element of ``items`` whose fields equal ``fields``."""
    if not isinstance(items, Sequence) or isinstance(items, str):
        raise ExprError(f"one(...): the first argument must be a list, not {type(items).__name__}")
    hits = [x for x in items if isinstance(x, Mapping)
            and all(x.get(k) == v for k, v in fields.items())]
    if len(hits) != 1:
        which = ", ".join(f"{k}={v!r}" for k, v in fields.items())
        raise ExprError(f"one(..., {which}): {len(hits)} elements match, expected exactly 1")
    return hits[0]


_FUNCTIONS = {"abs": abs, "min": min, "max": max, "len": len, "sum": sum, "one": _one}


def _key(obj: Any, key: Any, text: str) -> Any:
    if isinstance(obj, Mapping):
        if key not in obj:
            known = ", ".join(map(str, list(obj)[:12]))
            raise ExprError(f"{text}: no key {key!r} (keys: {known}"
                            f"{', ...' if len(obj) > 12 else ''})")
        return obj[key]
    if isinstance(obj, Sequence) and not isinstance(obj, str) and isinstance(key, int):
        if not -len(obj) <= key < len(obj):
            raise ExprError(f"{text}: index {key} outside a list of {len(obj)}")
        return obj[key]
    raise ExprError(f"{text}: cannot take {key!r} of a {type(obj).__name__}")


def evaluate(expression: str, data: Mapping[str, Any]) -> Any:
    """The value of ``expression`` on the JSON document ``data``."""
    try:
        tree = ast.parse(expression.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExprError(f"{expression!r}: not an expression ({exc.msg})") from None

    def ev(node: ast.AST) -> Any:
        text = ast.unparse(node)
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, str)):
            return node.value
        if isinstance(node, ast.Name):
            return data if node.id == "_" else _key(data, node.id, text)
        if isinstance(node, ast.Attribute):
            return _key(ev(node.value), node.attr, text)
        if isinstance(node, ast.Subscript):
            return _key(ev(node.value), ev(node.slice), text)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = ev(node.operand)
            return -v if isinstance(node.op, ast.USub) else +v
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            a, b = ev(node.left), ev(node.right)
            if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (a, b)):
                raise ExprError(f"{text}: arithmetic on {type(a).__name__} and "
                                f"{type(b).__name__}")
            try:
                return _BINOPS[type(node.op)](a, b)
            except ZeroDivisionError:
                raise ExprError(f"{text}: division by zero") from None
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id in _FUNCTIONS:
            args = [ev(a) for a in node.args]
            kwargs = {k.arg: ev(k.value) for k in node.keywords if k.arg is not None}
            return _FUNCTIONS[node.func.id](*args, **kwargs)
        raise ExprError(f"{text}: not allowed in a marker expression (names, attributes, "
                        "subscripts, + - * / **, abs/min/max/len/sum/one)")

    return ev(tree)


def _tidy_exponent(text: str) -> str:
    """``2.58e-06`` -> ``2.58e-6``, ``1.75e+06`` -> ``1.75e6``."""
    return re.sub(r"e([+-])0*(\d)", lambda m: "e" + ("-" if m[1] == "-" else "") + m[2], text)


def _sig(value: float, digits: int) -> str:
    """``digits`` significant digits, never in exponent form between 1e-4 and 1e15,
    trailing zeros kept (a converged figure quoted to that many digits)."""
    if value == 0:
        return "0"
    if not 1e-4 <= abs(value) < 1e15:
        return _tidy_exponent(format(value, f".{digits - 1}e"))
    decimals = max(0, digits - 1 - math.floor(math.log10(abs(value))))
    text = format(round(value, decimals), f".{decimals}f")
    return text


#: Formats beyond Python's: ``sigN`` (N significant digits in positional notation,
#: trailing zeros kept), ``space`` (an integer with spaces between thousands: 110 741),
#: ``pct`` (a fraction as a whole percentage: 0.273 -> 27 %), ``s`` (a string as it is).
NAMED_FORMATS = ("sigN", "space", "pct", "s")


def format_value(value: Any, spec: str | None, where: str = "") -> str:
    """``value`` written with ``spec`` (see the module docstring)."""
    if spec is None or spec == "":
        if isinstance(value, bool) or isinstance(value, str):
            return str(value).lower() if isinstance(value, bool) else value
        if isinstance(value, int):
            return str(value)
        raise ExprError(f"{where}: a {type(value).__name__} value needs a format "
                        "(e.g. :.3g), the docs never print a float's repr")
    if spec == "s":
        return str(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ExprError(f"{where}: format {spec!r} needs a number, got {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ExprError(f"{where}: the value is {value} (not a finite number)")
    m = re.fullmatch(r"sig(\d+)", spec)
    if m:
        return _sig(float(value), int(m[1]))
    if spec == "space":
        return format(round(value), ",d").replace(",", " ")
    if spec == "pct":
        return f"{100 * value:.0f} %"
    try:
        return _tidy_exponent(format(value, spec))
    except ValueError as exc:
        raise ExprError(f"{where}: format {spec!r}: {exc}") from None
