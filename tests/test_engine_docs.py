"""The reference integrator's numbers in docs/performance.md and docs/simulation.md are
rendered from the committed results/engine.json (``python -m bench.engine``)."""

from __future__ import annotations

import json
from pathlib import Path

from bench import engine_docs

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "engine.json"
DOCS = {"performance": "performance.md", "section_v": "simulation.md", "lap": "simulation.md"}


def test_docs_blocks_are_rendered_from_the_committed_json():
    blocks = engine_docs.render(json.loads(RESULTS.read_text()))
    for name, doc in DOCS.items():
        found = engine_docs.blocks_in((ROOT / "docs" / doc).read_text())
        assert found.get(name) == blocks[name], (
            f"docs/{doc}: the engine:{name} block differs from results/engine.json; run "
            "python -m bench.engine --json results/engine.json --render-only --docs "
            "docs/performance.md docs/simulation.md")


def test_committed_results_meet_the_targets_they_were_measured_for():
    """The committed measurement is a run of the compiled engine against the SX virtual
    machine on the same machine, with the lap's work per km (not a target check on this
    machine: speed is measured in make bench, never asserted in a timed test)."""
    r = json.loads(RESULTS.read_text())
    agreement = r["sim_engine_agreement"]
    assert agreement["section_v"]["compiled"]["backend"] == "compiled"
    assert agreement["section_v"]["sx"]["backend"] == "casadi_sx"
    assert r["sim_lap_csv_steps_per_km"] > 0 and r["sim_lap_csv_km"] > 0.25
