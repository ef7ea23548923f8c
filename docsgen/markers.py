"""Find the markers of a document and render them (the syntax: :mod:`docsgen`).

Three kinds, all HTML comments (invisible on GitHub, kept in the file so that the next
render finds them again):

- a value, inside one line: ``<!--v SOURCE:EXPR:FORMAT-->text<!--/v-->``;
- a block, on lines of its own: ``<!--table SOURCE[:EXPR] FUNCTION-->``, the rendered
  lines, ``<!--/table-->``;
- a study's own begin/end block (``<!-- compare:begin -->`` ... ``<!-- compare:end -->``),
  rendered by the function :data:`docsgen.sources.LEGACY_BLOCKS` names for it, so that
  the study's ``--docs`` writer and ``make docs`` write the same lines.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
from collections.abc import Callable

from docsgen.expr import ExprError, evaluate, format_value

VALUE = re.compile(r"<!--v (?P<spec>[^\n]*?)-->(?P<text>[^\n]*?)<!--/v-->")
BLOCK_OPEN = re.compile(r"^<!--table (?P<spec>.*?)-->\s*$")
BLOCK_CLOSE = "<!--/table-->"
LEGACY_OPEN = re.compile(r"^<!-- (?P<name>[\w-]+):begin -->\s*$")
#: An inline code span (the capture group keeps it in ``re.split``'s output).
CODE_SPAN = re.compile(r"(`+[^`]*`+)")


class MarkerError(ValueError):
    """A marker that cannot be rendered: ``where`` is ``file:line``."""


@dataclasses.dataclass(frozen=True)
class Rendered:
    """One marker: where it is, what the document shows, what the results give."""

    where: str
    marker: str
    shown: str
    expected: str

    @property
    def stale(self) -> bool:
        return self.shown != self.expected

    def describe(self) -> str:
        if "\n" not in self.shown and "\n" not in self.expected:
            return (f"{self.where}: {self.marker} shows {self.shown!r}, the results give "
                    f"{self.expected!r}")
        a, b = self.shown.splitlines(), self.expected.splitlines()
        for i in range(max(len(a), len(b))):
            x = a[i] if i < len(a) else "<none>"
            y = b[i] if i < len(b) else "<none>"
            if x != y:
                return (f"{self.where}: {self.marker}, rendered line {i + 1}:\n"
                        f"    shown:    {x}\n    expected: {y}")
        return f"{self.where}: {self.marker} differs"


def _split_value_spec(spec: str, where: str) -> tuple[str, str, str | None]:
    """``SOURCE:EXPR[:FORMAT]`` -> its three parts."""
    source, sep, rest = spec.partition(":")
    if not sep or not source.strip() or not rest.strip():
        raise MarkerError(f"{where}: <!--v {spec}-->: expected SOURCE:EXPR or "
                          "SOURCE:EXPR:FORMAT")
    expr, sep, fmt = rest.rpartition(":")
    if not sep:
        expr, fmt = rest, None
    return source.strip(), expr.strip(), fmt


def resolve_function(name: str, where: str) -> Callable:
    """``module:function`` (or a name of :mod:`docsgen.tables`) as a callable."""
    module, sep, attr = name.partition(":")
    if not sep:
        module, attr = "docsgen.tables", name
    try:
        fn = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise MarkerError(f"{where}: table function {name!r} not found ({exc})") from None
    if not callable(fn):
        raise MarkerError(f"{where}: {name!r} is not a function")
    return fn


_CALL = re.compile(r"^(?P<fn>[\w.:]+)(?:\((?P<args>.*)\))?$")


def _block_spec(spec: str, where: str):
    """``SOURCE[:EXPR] FUNCTION[(key=literal, ...)]`` -> source, expr, function, kwargs."""
    head, _, call = spec.strip().partition(" ")
    m = _CALL.match(call.strip())
    if not head or not m:
        raise MarkerError(f"{where}: <!--table {spec}-->: expected SOURCE[:EXPR] FUNCTION")
    source, _, expr = head.partition(":")
    kwargs = {}
    if m["args"]:
        import ast

        try:
            node = ast.parse(f"f({m['args']})", mode="eval").body
            kwargs = {k.arg: ast.literal_eval(k.value) for k in node.keywords}
            if node.args:
                raise ValueError("positional arguments")
        except (SyntaxError, ValueError) as exc:
            raise MarkerError(f"{where}: {call!r}: arguments must be key=literal ({exc})"
                              ) from None
    return source, expr or None, m["fn"], kwargs


class Renderer:
    """Renders the markers of documents from the sources of one repository root."""

    def __init__(self, load_source: Callable[[str, str], object], legacy: dict | None = None):
        self._load = load_source
        self._legacy = legacy or {}

    def _value(self, source: str, expr: str | None, where: str):
        data = self._load(source, where)
        if expr is None:
            return data
        try:
            return evaluate(expr, data)
        except ExprError as exc:
            raise MarkerError(f"{where}: {source}:{expr}: {exc}") from None

    def _table(self, source, expr, fn_name, kwargs, where, strip=True) -> str:
        value = self._value(source, expr, where)
        fn = resolve_function(fn_name, where)
        try:
            text = fn(value, **kwargs)
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise MarkerError(f"{where}: {fn_name}({source}{':' + expr if expr else ''}): "
                              f"{type(exc).__name__}: {exc}") from None
        if not isinstance(text, str):
            raise MarkerError(f"{where}: {fn_name} returned {type(text).__name__}, not text")
        return text.strip("\n") if strip else text

    def render(self, text: str, label: str) -> tuple[str, list[Rendered]]:
        """``text`` with every marker rendered, and what each marker showed/gives."""
        lines = text.split("\n")
        out: list[str] = []
        found: list[Rendered] = []
        fence = None  # markers inside fenced code are examples, not markers
        i = 0
        while i < len(lines):
            line = lines[i]
            where = f"{label}:{i + 1}"
            stripped = line.lstrip()
            if fence is not None or stripped.startswith(("```", "~~~")):
                if fence is None:
                    fence = stripped[:3]
                elif stripped.startswith(fence):
                    fence = None
                out.append(line)
                i += 1
                continue
            m = BLOCK_OPEN.match(line)
            legacy = LEGACY_OPEN.match(line)
            if m or (legacy and legacy["name"] in self._legacy):
                if m:
                    close = BLOCK_CLOSE
                    source, expr, fn, kwargs = _block_spec(m["spec"], where)
                    marker = f"<!--table {m['spec']}-->"
                else:
                    name = legacy["name"]
                    close = f"<!-- {name}:end -->"
                    source, expr, fn, kwargs = self._legacy[name]
                    marker = f"<!-- {name}:begin -->"
                try:
                    j = lines.index(close, i + 1)
                except ValueError:
                    raise MarkerError(f"{where}: {marker} has no {close} after it") from None
                # A study's own block is written as the study writes it (the lines
                # between the markers exactly); a table block without blank edges.
                shown = "\n".join(lines[i + 1:j])
                expected = self._table(source, expr, fn, kwargs, where, strip=bool(m))
                found.append(Rendered(where, marker, shown, expected))
                out += [line, *expected.split("\n"), close]
                i = j + 1
                continue
            if "<!--table" in "".join(CODE_SPAN.split(line)[::2]) or line.strip() == BLOCK_CLOSE:
                raise MarkerError(f"{where}: a table marker must be alone on its line: {line!r}")

            def value(vm, where=where):
                source, expr, fmt = _split_value_spec(vm["spec"], where)
                v = self._value(source, expr, where)
                try:
                    expected = format_value(v, fmt, f"{where}: {source}:{expr}")
                except ExprError as exc:
                    raise MarkerError(str(exc)) from None
                found.append(Rendered(where, f"<!--v {vm['spec']}-->", vm["text"], expected))
                return f"<!--v {vm['spec']}-->{expected}<!--/v-->"

            # Markers inside inline code (`...`) are examples: only the parts between
            # code spans are rendered.
            parts = CODE_SPAN.split(line)
            new = "".join(p if k % 2 else VALUE.sub(value, p) for k, p in enumerate(parts))
            if "<!--v " in "".join(VALUE.sub("", p) for p in parts[::2]):
                raise MarkerError(f"{where}: a value marker without its <!--/v--> on the "
                                  f"same line: {line!r}")
            out.append(new)
            i += 1
        return "\n".join(out), found
