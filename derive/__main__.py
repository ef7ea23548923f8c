"""``python -m derive --out generated``: run the derivation and write the artifacts."""

from __future__ import annotations

import argparse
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m derive",
        description="Run the derivation and write the artifacts (make derive); needs the "
                    "derive extra (SymPy).")
    ap.add_argument("--out", type=Path, default=Path("generated"),
                    help="output directory (default: generated)")
    ap.add_argument("--report", type=Path, default=None,
                    help="also write the derivation report (docs/derivation-report.md)")
    ap.add_argument("--share-reciprocals", action="store_true",
                    help="compute each repeated divisor's reciprocal once (faster on an MCU; "
                    "rounds differently from the committed generated/, see derive/emit.py)")
    args = ap.parse_args(argv)
    try:
        from derive.emit import generate
    except ImportError as exc:
        return _missing(exc)
    t0 = time.perf_counter()
    man = generate(args.out, share_reciprocals=args.share_reciprocals)
    dt = time.perf_counter() - t0
    if args.report is not None:
        from derive.config import DeriveConfig
        from derive.controller import build_controller
        from derive.report import render

        t1 = time.perf_counter()
        text = render(build_controller(DeriveConfig()), man)
        args.report.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.report.with_suffix(".tmp")
        tmp.write_text(text)
        tmp.replace(args.report)
        print(f"derive: wrote {args.report} in {time.perf_counter() - t1:.2f} s")
    for name, f in sorted(man["functions"].items()):
        print(f"  {name:28s} {f['n_instructions']:6d} instructions  ({f['c_file']})")
    print(f"derive: wrote {args.out}/ in {dt:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
