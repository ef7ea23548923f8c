"""generated/ is a golden file: regenerating it must give byte-identical output."""

from __future__ import annotations

import difflib
from pathlib import Path

from derive.emit import generate

GENERATED = Path(__file__).resolve().parents[1] / "generated"


def test_generated_is_up_to_date(tmp_path):
    out = tmp_path / "generated"
    generate(out)
    committed = {p.name for p in GENERATED.iterdir() if p.is_file()}
    fresh = {p.name for p in out.iterdir() if p.is_file()}
    assert fresh == committed, (
        f"generated/ file set differs (missing {sorted(fresh - committed)}, "
        f"stale {sorted(committed - fresh)}): run `make derive`")
    for name in sorted(fresh):
        a = (GENERATED / name).read_text().splitlines()
        b = (out / name).read_text().splitlines()
        if a != b:
            diff = "\n".join(list(difflib.unified_diff(a, b, f"generated/{name}", "fresh",
                                                       lineterm="", n=1))[:40])
            raise AssertionError(f"generated/{name} is stale; run `make derive`.\n{diff}")


def test_generate_is_deterministic(tmp_path):
    generate(tmp_path / "a")
    generate(tmp_path / "b")
    for p in sorted((tmp_path / "a").iterdir()):
        assert p.read_bytes() == (tmp_path / "b" / p.name).read_bytes(), p.name


def test_every_file_is_stamped():
    for p in GENERATED.iterdir():
        if p.is_file():
            head = p.read_text()[:400]
            assert "DO NOT EDIT" in head and "make derive" in head, p.name
