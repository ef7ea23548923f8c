"""``python -m docsgen [--check] [--root DIR]`` and ``python -m docsgen refresh NAME ...``.

Without ``--check``: render every marker of README.md, docs/*.md and
embedded/README.md.in in place from the committed results (``make docs``).
``--check``: change nothing; list every marker whose text differs from its results and
exit 1 (``make docs`` then fixes them).  ``refresh NAME ...``: re-measure the named
results (``results/NAME.json``, :mod:`docsgen.refresh`; ``refresh --list`` names
them) and write them; then run ``make docs``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from docsgen import MarkerError, render_repository

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["refresh"]:
        from docsgen.refresh import main as refresh

        return refresh(argv[1:])
    ap = argparse.ArgumentParser(prog="python -m docsgen", description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true",
                    help="change nothing; exit 1 if a document differs from its results")
    ap.add_argument("--root", type=Path, default=ROOT, help="repository root")
    args = ap.parse_args(argv)
    try:
        found, changed = render_repository(args.root, write=not args.check)
    except MarkerError as exc:
        print(f"docs: {exc}", file=sys.stderr)
        return 2
    stale = [r for r in found if r.stale]
    if args.check:
        for r in stale:
            print(f"docs: {r.describe()}", file=sys.stderr)
        if stale or changed:
            print(f"docs: {len(stale)} of {len(found)} rendered figures differ from the "
                  "results they name: run `make docs`", file=sys.stderr)
            return 1
        print(f"docs: {len(found)} rendered figures and tables match the results")
        return 0
    for doc in changed:
        print(f"docs: rendered {doc.relative_to(args.root)}")
    print(f"docs: {len(found)} figures and tables, {len(stale)} changed")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
