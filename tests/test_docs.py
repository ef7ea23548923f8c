"""The docs show what the committed results give (docs/rendering.md, ``make docs``)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from docsgen import MarkerError, render_repository
from docsgen.expr import ExprError, evaluate, format_value
from docsgen.markers import Renderer
from docsgen.sources import LEGACY_BLOCKS, Sources

ROOT = Path(__file__).resolve().parents[1]


def _copy_repo(tmp_path: Path) -> Path:
    """The documents and their sources, copied (the renderer reads nothing else)."""
    dst = tmp_path / "repo"
    for rel in ("README.md", "docs", "results", "embedded/README.md.in",
                "generated/manifest.json"):
        src = ROOT / rel
        (dst / rel).parent.mkdir(parents=True, exist_ok=True)
        if src.is_dir():
            shutil.copytree(src, dst / rel)
        else:
            shutil.copyfile(src, dst / rel)
    return dst


def test_the_committed_docs_match_the_committed_results():
    """What `make docs` in a fresh clone would change: nothing."""
    found, changed = render_repository(ROOT)
    stale = [r.describe() for r in found if r.stale]
    assert not stale and not changed, "run `make docs`:\n" + "\n".join(stale)
    # Every kind of marker is in use, and the README's numbers are rendered ones.
    assert sum(r.where.startswith("README.md") for r in found) >= 30
    assert any(r.marker.startswith("<!-- compare:begin") for r in found)


def test_a_changed_result_fails_the_check_and_names_the_place(tmp_path):
    repo = _copy_repo(tmp_path)
    file = repo / "results" / "section_v.json"
    data = json.loads(file.read_text())
    data["final"]["d_mm"] += 1e-4  # a re-measured final d
    file.write_text(json.dumps(data))
    found, changed = render_repository(repo)
    stale = [r for r in found if r.stale]
    assert stale and repo / "README.md" in changed
    readme = next(r for r in stale if r.where.startswith("README.md:"))
    assert "section_v:final.d_mm" in readme.marker and readme.shown != readme.expected
    assert "the results give" in readme.describe()
    # `make docs` writes it, after which the check passes again.
    render_repository(repo, write=True)
    found, changed = render_repository(repo)
    assert not any(r.stale for r in found) and not changed


def test_a_changed_table_row_fails_the_check(tmp_path):
    repo = _copy_repo(tmp_path)
    file = repo / "results" / "compare.json"
    data = json.loads(file.read_text())
    data["rows"][0]["d_rms_late"] *= 2
    file.write_text(json.dumps(data))
    found, _ = render_repository(repo)
    where = {r.where.split(":")[0] for r in found if r.stale}
    assert "docs/comparison.md" in where  # the study's own block, through its adapter


def _render(text: str, data: dict) -> str:
    r = Renderer(lambda name, where: data[name], LEGACY_BLOCKS)
    return r.render(text, "t.md")[0]


def test_marker_syntax():
    data = {"r": {"a": {"b": 1.23456e-6}, "rows": [{"k": "x", "v": 3}, {"k": "y", "v": 4}],
                  "n": 110741, "s": "sampled"}}
    assert _render("d = <!--v r:a.b*1e6:.3g-->?<!--/v--> um", data) == \
        "d = <!--v r:a.b*1e6:.3g-->1.23<!--/v--> um"
    assert "-->1.23e-6<" in _render("<!--v r:a.b:.3g-->?<!--/v-->", data)
    assert "-->4<" in _render("<!--v r:one(rows, k='y').v-->?<!--/v-->", data)
    assert "-->110 741<" in _render("<!--v r:n:space-->?<!--/v-->", data)
    assert "-->2.5<" in _render("<!--v r:a['odd key']:g-->?<!--/v-->",
                                {"r": {"a": {"odd key": 2.5}}})
    assert "-->sampled<" in _render("`x` <!--v r:s-->?<!--/v--> `<!--v nope:x-->`", data)
    # Markers inside code are examples and stay as they are.
    fenced = "```\n<!--v nope:x-->?<!--/v-->\n```"
    assert _render(fenced, data) == fenced
    # A block: the lines between are the function's output.
    text = "<!--table r:rows docsgen.tables:printed(first=1)-->\nold\n<!--/table-->"
    out = _render(text, {"r": {"rows": ["line one", "line two"]}})
    assert out.splitlines()[1:-1] == ["```", "line one", "```"]


@pytest.mark.parametrize("text, match", [
    ("<!--v r:missing:.3g-->?<!--/v-->", "no key 'missing'"),
    ("<!--v r:a.b:.3g-->?", "without its <!--/v-->"),
    ("<!--v r:a.b-->?<!--/v-->", "needs a format"),
    ("<!--v r:__import__('os'):s-->?<!--/v-->", "not allowed"),
    ("<!--table r nope_function-->\n<!--/table-->", "not found"),
    ("<!--table r printed-->\nno end", "has no <!--/table-->"),
])
def test_marker_errors_name_the_place(text, match):
    with pytest.raises(MarkerError, match=match) as err:
        _render(text, {"r": {"a": {"b": 1.0}}})
    assert str(err.value).startswith("t.md:1")


def test_expressions_and_formats():
    doc = {"x": [{"a": 1, "b": 2.0}], "y": 3.0}
    assert evaluate("x[0].b / y", doc) == pytest.approx(2 / 3)
    assert evaluate("max(y, 5) - abs(-1)", doc) == 4
    with pytest.raises(ExprError):
        evaluate("[i for i in x]", doc)
    assert format_value(1.75e6, ".3g") == "1.75e6"
    assert format_value(0.0053677, "sig3") == "0.00537"
    assert format_value(0.273, "pct") == "27 %"
    with pytest.raises(ExprError, match="not a finite number"):
        format_value(float("nan"), ".3g")


def test_sources_name_every_results_file():
    names = Sources(ROOT).names()
    listed = (ROOT / "results" / "README.md").read_text()
    for p in (ROOT / "results").glob("*.json"):
        assert p.stem in names and f"`{p.name}`" in listed, p.name
