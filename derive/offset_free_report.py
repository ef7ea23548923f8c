"""Render the offset-free law's audit into docs/offset-free-law.md (run by ``make audit``).

``python -m derive.offset_free_report --audit out/audit/audit.json --docs
docs/offset-free-law.md`` takes the offset-free rows of ``make audit``'s results, adds
what ``derive/`` computes itself (the steady states on a circle and their eigenvalues,
``derive.steady_state``; the law's cost in CasADi instructions against the corrected
law, ``build_controller(..., offset=False)``), and writes them between the page's
``offset-free-audit`` markers: a table rendered from a JSON block that is written
beside it, so the page carries its own numbers (``tests/test_offset_free_docs.py``
renders the table again from that block and compares).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

BEGIN, END = "<!-- offset-free-audit:begin -->", "<!-- offset-free-audit:end -->"
LAWS = ("offset_free", "offset_free_negative_control")
#: The worst state's entries the page prints.
STATE_KEYS = ("d", "theta", "beta", "u_tilde1", "v1_ref", "bhat", "l", "what1", "w0_1",
              "force1", "p_k_b", "p_gamma_w1", "p_w_max1")
DEC_KEYS = ("R_b", "damping", "proj_w", "extra_bound", "young_gap", "slack15")
#: Steady states computed: Section V's robot at three wheelbases, 0.5 N of friction.
STEADY_L = (1.3, 0.8, 1.4)
STEADY_FORCE = (-0.5, 0.0)


def _g(x) -> str:
    return "-" if x is None else f"{x:.4g}"


def audit_rows(audit: dict) -> list[dict]:
    """The offset-free law's and its negative control's results, trimmed for the page."""
    out = []
    for e in audit["results"]:
        if e["law"] not in LAWS:
            continue
        out.append({
            "law": e["law"], "n_starts": e["n_starts"], "n_resolved": e["n_resolved"],
            "n_violations": e["n_violations"], "worst_excess": e["worst_excess"],
            "worst_family": e["worst_family"],
            "worst_unresolved_excess_50_digits": e["worst_unresolved_excess_50_digits"],
            "decomposition": {k: e["decomposition"][k] for k in DEC_KEYS},
            "worst_state": {k: e["worst_state"][k] for k in STATE_KEYS},
            "by_family": {f: {k: v[k] for k in ("n_starts", "n_resolved", "n_violations",
                                                "worst_excess")}
                          for f, v in e["by_family"].items()},
        })
    missing = set(LAWS) - {r["law"] for r in out}
    if missing:
        raise ValueError(f"audit.json has no results for {sorted(missing)}: run `make audit` "
                         "with a controller that has the offset estimates")
    return out


def steady_states() -> list[dict]:
    """The steady states of the offset-free law on Section V's circle, and the paper-type
    law's residual there (derive.steady_state)."""
    from derive.audit import audit_parameters
    from derive.config import LAW_VARIANTS, DeriveConfig
    from derive.controller import build_controller
    from derive.steady_state import equilibrium

    build = build_controller(DeriveConfig())
    out = []
    for law in ("offset_free", "corrected"):
        values = dict(LAW_VARIANTS[law])
        params = dict(zip(build.params, audit_parameters(build, 0.0, values), strict=True))
        for l in STEADY_L:
            ss = equilibrium(build, params, [1.0, 1.0, 0.05, l, 0.4, 0.0], STEADY_FORCE, 0.2,
                             3.0, 2.0).as_dict()
            out.append({"law": law, "l": l, **ss})
    return out


def cost() -> dict:
    """CasADi instructions of the generated controllers with and without the compensation."""
    from derive.config import DeriveConfig, HFunction
    from derive.controller import build_controller

    out = {}
    for h in HFunction:
        with_ = int(build_controller(DeriveConfig(h=h)).controller.n_instructions())
        without = int(build_controller(DeriveConfig(h=h), offset=False)
                      .controller.n_instructions())
        out[h.value] = {"with_offset": with_, "without_offset": without,
                        "offset_costs": with_ - without}
    return out


def render(data: dict) -> str:
    """The block between the markers, from ``data`` (the JSON it also carries)."""
    # From the JSON as the page stores it (sorted keys): the block renders back to itself.
    data = json.loads(json.dumps(data, sort_keys=True))
    rows = data["audit"]
    head = ("| law | starts | resolved | violations | worst excess | family | R_b | damping "
            "| proj_w | extra bound | young | slack15 |\n|---|---|---|---|---|---|---|---|---|"
            "---|---|---|")
    lines = [head]
    for r in rows:
        dec = r["decomposition"]
        lines.append(f"| {r['law']} | {r['n_starts']} | {r['n_resolved']} | "
                     f"{r['n_violations']} | {_g(r['worst_excess'])} | {r['worst_family']} | "
                     + " | ".join(_g(dec[k]) for k in DEC_KEYS) + " |")
    fam = ["", "| family | " + " | ".join(r["law"] for r in rows) + " |",
           "|---|" + "---|" * len(rows)]
    for f in rows[0]["by_family"]:
        fam.append(f"| {f} | " + " | ".join(
            f"{r['by_family'][f]['n_violations']} violations, {r['by_family'][f]['n_resolved']}"
            f" of {r['by_family'][f]['n_starts']} resolved, worst "
            f"{_g(r['by_family'][f]['worst_excess'])}" for r in rows) + " |")
    unresolved = [f"{r['law']}: {r['n_starts'] - r['n_resolved']} (worst 50-digit excess "
                  f"{_g(r['worst_unresolved_excess_50_digits'])})" for r in rows
                  if r["n_resolved"] < r["n_starts"]]
    if unresolved:
        fam += ["", "Optima that double does not resolve (its excess disagrees with the "
                "50-digit replay by more than 1e-3 relative: states at the box's edges where "
                "chi is astronomically large), not counted above: " + "; ".join(unresolved)
                + "."]
    states = ["", "Worst states:", ""]
    for r in rows:
        states.append(f"- {r['law']}: " + ", ".join(f"{k} = {_g(v)}"
                                                   for k, v in r["worst_state"].items()))
    ss = ["", "Steady states on Section V's circle (kappa = 0.2, v1* = 3 m/s, a force of "
          f"{_g(STEADY_FORCE[0])} N on v1, chat = 2; `derive/steady_state.py`): the "
          "largest entry of the closed loop's right-hand side at the exact state (d = theta "
          "= 0, v1 = v1*, bhat = 1/l, what solving v_dot = 0) and the eigenvalues of its "
          "Jacobian (real parts):", "",
          "| law | l | what1 | max abs rhs (entry) | eigenvalues, real parts |",
          "|---|---|---|---|---|"]
    for s in data["steady_states"]:
        ev = ", ".join(_g(x) for x in s["eigenvalues_real"])
        ss.append(f"| {s['law']} | {s['l']} | {_g(s['state']['what1'])} | "
                  f"{_g(s['rhs_max'])} ({s['rhs_largest']['entry']}) | {ev} |")
    c = data["cost"]
    cost_line = ["", f"Cost: {c['tan']['offset_costs']} CasADi instructions. The generated "
                 f"controller has {c['tan']['with_offset']}; the same derivation without the "
                 f"compensation (`build_controller(..., offset=False)`: the corrected law "
                 f"with the same inputs and outputs) {c['tan']['without_offset']} (h = "
                 f"identity: {c['identity']['with_offset']} and "
                 f"{c['identity']['without_offset']})."]
    block = json.dumps(data, indent=1, sort_keys=True)
    return "\n".join(["", *lines, *fam, *states, *ss, *cost_line, "",
                      "```json offset_free_audit", block, "```", ""])


def write_block(path: Path, text: str) -> None:
    """Replace what lies between the markers of ``path`` by ``text``."""
    page = path.read_text()
    if BEGIN not in page or END not in page:
        raise ValueError(f"{path} has no {BEGIN} ... {END} block")
    a, b = page.index(BEGIN) + len(BEGIN), page.index(END)
    path.write_text(page[:a] + "\n" + text + page[b:])


def stated(page: str) -> dict:
    """The JSON block of the page (what the table was rendered from)."""
    m = re.search(r"```json offset_free_audit\n(.*?)\n```", page, re.S)
    if m is None:
        raise ValueError("the page has no offset_free_audit block: run `make audit`")
    return json.loads(m.group(1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m derive.offset_free_report",
                                 description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--audit", type=Path, default=Path("out/audit/audit.json"))
    ap.add_argument("--docs", type=Path, default=Path("docs/offset-free-law.md"))
    args = ap.parse_args(argv)
    audit = json.loads(args.audit.read_text())
    data = {"audit": audit_rows(audit), "settings": audit["settings"],
            "steady_states": steady_states(), "cost": cost()}
    write_block(args.docs, render(data))
    print(f"offset_free_report: wrote {args.docs}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
