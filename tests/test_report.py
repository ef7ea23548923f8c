"""docs/derivation-report.md is reproducible: rendering it again gives the committed text.

`make derive` writes only generated/; the report (50-digit cross-checks, Lyapunov
audits, the short seeded adversarial searches) is `make report`. This renders it
from the committed manifest, as `make report` does, and diffs: a change in derive/
that moves anything the report states fails here with the hint to run `make report`.
"""

from __future__ import annotations

import difflib
import json
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
REPORT = REPO / "docs" / "derivation-report.md"
MANIFEST = REPO / "generated" / "manifest.json"


def test_report_names_the_current_derivation():
    from derive.emit import source_hash, stamp_text

    first = REPORT.read_text().splitlines()[0]
    assert first == f"<!-- {stamp_text(source_hash())} -->", (
        "docs/derivation-report.md was rendered from another derivation source: "
        "run `make report`")


def test_report_is_reproducible(build_tan):
    from derive.report import render

    fresh = render(build_tan, json.loads(MANIFEST.read_text())).splitlines()
    committed = REPORT.read_text().splitlines()
    if fresh != committed:
        diff = "\n".join(list(difflib.unified_diff(committed, fresh, "docs/derivation-report.md",
                                                   "fresh", lineterm="", n=1))[:40])
        raise AssertionError(f"docs/derivation-report.md is stale; run `make report`.\n{diff}")


def test_report_only_refuses_a_stale_manifest(tmp_path):
    import pytest

    from derive.__main__ import main

    man = json.loads(MANIFEST.read_text())
    man["derive_source_sha256"] = "0" * 64
    (tmp_path / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(SystemExit, match="run `make derive` first"):
        main(["--out", str(tmp_path), "--report", str(tmp_path / "r.md"), "--report-only"])
    assert not (tmp_path / "r.md").exists()
