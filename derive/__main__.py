"""``python -m derive --out generated``: run the derivation and write the artifacts."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from derive.emit import generate


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m derive", description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("generated"),
                    help="output directory (default: generated)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    man = generate(args.out)
    dt = time.perf_counter() - t0
    for name, f in sorted(man["functions"].items()):
        print(f"  {name:28s} {f['n_instructions']:6d} instructions  ({f['c_file']})")
    print(f"derive: wrote {args.out}/ in {dt:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
