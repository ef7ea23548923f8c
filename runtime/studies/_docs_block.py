"""The generated block of a documentation page: what a study writes between its markers.

Every study that renders into a page (``--docs``) replaces the text between its
``<!-- NAME:begin -->`` and ``<!-- NAME:end -->`` lines the same way, so that
``make docs`` (docsgen) and the study write the same bytes.
"""

from __future__ import annotations

from pathlib import Path


def replace_block(path: Path, begin: str, end: str, text: str) -> None:
    """Write ``begin``, a newline, ``text`` and ``end`` in place of ``path``'s block.

    Raises
    ------
    ValueError
        The page has no ``begin`` ... ``end`` block (naming the page and the markers).
    """
    page = Path(path).read_text()
    if begin not in page or end not in page or page.index(end) < page.index(begin):
        raise ValueError(f"{path}: no {begin} ... {end} block")
    a, b = page.index(begin) + len(begin), page.index(end)
    Path(path).write_text(page[:a] + "\n" + text + page[b:])
