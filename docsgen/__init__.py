"""The docs' numbers, rendered from the committed results (``make docs``).

Every figure a study measured is written in README.md, docs/*.md and
embedded/README.md.in by this renderer, from the JSON the study wrote (committed under
``results/``, see ``results/README.md``), never typed.  ``make docs`` renders in place;
``python -m docsgen --check`` (run by ``tests/test_docs.py``) fails, naming the file,
the line, what the document shows and what the results give, when a document differs
from its results.  The syntax (docs/rendering.md):

``<!--v SOURCE:EXPR:FORMAT-->text<!--/v-->``
    A value inside a line.  ``SOURCE`` names the results (``section_v`` is
    ``results/section_v.json``; also ``manifest``, ``derivation``, ``defaults``:
    :mod:`docsgen.sources`), ``EXPR`` walks and combines it (``final.d*1e3``,
    ``one(rows, scenario='circle').d_rms``: :mod:`docsgen.expr`), ``FORMAT`` is a
    Python format spec (``.7f``, ``.3g``) or ``sigN``, ``space``, ``pct``, ``s``.

``<!--table SOURCE[:EXPR] FUNCTION[(key=literal, ...)]-->`` ... ``<!--/table-->``
    Lines of their own: the lines between are ``FUNCTION(value, **kwargs)``, a function
    of :mod:`docsgen.tables` by name or any ``module:function``.

``<!-- NAME:begin -->`` ... ``<!-- NAME:end -->``
    A study's own block (:data:`docsgen.sources.LEGACY_BLOCKS`), rendered as the study
    writes it.
"""

from __future__ import annotations

from pathlib import Path

from docsgen.markers import MarkerError, Rendered, Renderer
from docsgen.sources import DOCUMENTS, LEGACY_BLOCKS, Sources

__all__ = ["MarkerError", "Rendered", "documents", "render_repository"]


def documents(root: Path) -> list[Path]:
    """The rendered documents of the repository at ``root``."""
    out: list[Path] = []
    for pattern in DOCUMENTS:
        out += sorted(p for p in Path(root).glob(pattern) if p.is_file())
    return out


def render_repository(root: Path, *, write: bool = False
                      ) -> tuple[list[Rendered], list[Path]]:
    """Render every document of ``root``.

    Returns every marker found (with what it shows and what the results give) and the
    documents whose text changed (written when ``write``).
    """
    root = Path(root)
    renderer = Renderer(Sources(root), LEGACY_BLOCKS)
    found: list[Rendered] = []
    changed: list[Path] = []
    for doc in documents(root):
        text = doc.read_text(encoding="utf-8")
        new, marks = renderer.render(text, str(doc.relative_to(root)))
        found += marks
        if new != text:
            changed.append(doc)
            if write:
                doc.write_text(new, encoding="utf-8")
    return found, changed
