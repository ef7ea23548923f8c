"""``python -m derive --out generated``: run the derivation and write the artifacts.

``make derive`` writes ``generated/`` only (a few seconds). The derivation report
(docs/derivation-report.md: the 50-digit cross-checks, the Lyapunov audits, the
short adversarial searches; tens of seconds) is ``make report``:
``python -m derive --out generated --report docs/derivation-report.md --report-only``
renders it from the manifest already in ``generated/``, refusing a manifest that an
older derivation source wrote. tests/test_report.py renders it again and diffs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def _missing(exc: ImportError) -> int:
    name = exc.name or str(exc)
    if name.split(".")[0] in ("sympy", "mpmath"):
        print(f"python -m derive: {name} is not installed; the derivation needs the derive "
              "extra: pip install 'nhtrack[derive]' (or pip install -e '.[derive]' in a clone)",
              file=sys.stderr)
        return 2
    raise exc


def _write_report(path: Path, manifest: dict) -> None:
    from derive.config import DeriveConfig
    from derive.controller import build_controller
    from derive.report import render

    t1 = time.perf_counter()
    text = render(build_controller(DeriveConfig()), manifest)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text)
    tmp.replace(path)
    print(f"derive: wrote {path} in {time.perf_counter() - t1:.2f} s")


def _current_manifest(out: Path) -> dict:
    """The manifest in ``out``, if the current derivation source wrote it."""
    from derive.emit import source_hash

    path = out / "manifest.json"
    if not path.is_file():
        raise SystemExit(f"python -m derive --report-only: no {path}; run `make derive` first")
    man = json.loads(path.read_text())
    if man.get("derive_source_sha256") != source_hash():
        raise SystemExit(f"python -m derive --report-only: {path} was written by another "
                         "derivation source (derive_source_sha256 differs); run `make derive` "
                         "first")
    return man


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m derive",
        description="Run the derivation and write the artifacts (make derive); needs the "
                    "derive extra (SymPy).")
    ap.add_argument("--out", type=Path, default=Path("generated"),
                    help="output directory (default: generated)")
    ap.add_argument("--report", type=Path, default=None,
                    help="also write the derivation report (docs/derivation-report.md)")
    ap.add_argument("--report-only", action="store_true",
                    help="with --report: render it from the manifest already in --out "
                    "(written by the current derivation source) instead of regenerating")
    # The emission passes (derive/emission.py; all on for the committed generated/).
    ap.add_argument("--no-share-reciprocals", dest="share_reciprocals", action="store_false",
                    help="divide as the derivation wrote it instead of computing each repeated "
                    "divisor's reciprocal once (derive/reciprocals.py)")
    ap.add_argument("--no-share-trig", dest="share_trig", action="store_false",
                    help="call tan(x) instead of dividing sin(x) by a needed cos(x) "
                    "(derive/trig.py)")
    ap.add_argument("--no-larger-operand-first", dest="larger_operand_first",
                    action="store_false", help="keep CasADi's evaluation order of the C "
                    "statements (derive/c_order.py)")
    ap.add_argument("--no-hoist-pointer-tests", dest="hoist_pointer_tests",
                    action="store_false", help="test the C's argument and result pointers at "
                    "every entry, as CasADi writes it (derive/c_postprocess.py)")
    ap.add_argument("--no-explicit-spills", dest="explicit_spills", action="store_false",
                    help="leave the double controller's register allocation to the compiler "
                    "instead of spilling explicitly (derive/c_spill.py)")
    args = ap.parse_args(argv)
    if args.report_only and args.report is None:
        ap.error("--report-only needs --report PATH")
    try:
        from derive.emission import Emission
        from derive.emit import generate
    except ImportError as exc:
        return _missing(exc)
    if args.report_only:
        _write_report(args.report, _current_manifest(args.out))
        return 0
    t0 = time.perf_counter()
    man = generate(args.out, emission=Emission(
        share_trig=args.share_trig, share_reciprocals=args.share_reciprocals,
        larger_operand_first=args.larger_operand_first,
        hoist_pointer_tests=args.hoist_pointer_tests,
        explicit_spills=args.explicit_spills and args.hoist_pointer_tests))
    dt = time.perf_counter() - t0
    for name, f in sorted(man["functions"].items()):
        print(f"  {name:28s} {f['n_instructions']:6d} instructions  ({f['c_file']})")
    print(f"derive: wrote {args.out}/ in {dt:.2f} s")
    if args.report is not None:
        _write_report(args.report, man)
    return 0


if __name__ == "__main__":
    sys.exit(main())
