"""Command line of the sampled-data study: ``table`` (``make sampled``) and ``campaign``."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from runtime.studies._json import clean
from runtime.studies.sampled import _markdown
from runtime.studies.sampled._table import build


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m runtime.studies.sampled",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("part", choices=("table", "campaign"))
    ap.add_argument("--out", type=Path, default=Path("out/sampled"))
    ap.add_argument("--jobs", type=int, default=min(2, len(os.sched_getaffinity(0))),
                    help="worker processes (default 2)")
    ap.add_argument("--quick", action="store_true",
                    help="table: the paper's robot only, no convergence check; "
                         "campaign: a few points per part")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.part == "table":
        rep = clean(build(corners=not args.quick, jobs=args.jobs, check=not args.quick))
        (args.out / "sampled.json").write_text(json.dumps(rep, indent=1) + "\n")
        md = _markdown.markdown(rep)
        (args.out / "sampled.md").write_text(md)
        print(_markdown.paper_robot_table(rep["rows"]))
        print()
        print(_markdown.targets_text(rep["targets"]))
        print(f"wrote {args.out}/sampled.json ({len(rep['rows'])} rows) and sampled.md in "
              f"{rep['wall_s']:.0f} s", file=sys.stderr)
        return 0
    from runtime.studies.sampled._campaign import run_campaign

    rep = run_campaign(args.out, jobs=args.jobs, quick=args.quick)
    print(f"wrote {args.out}/campaign.json and campaign.md in {rep['wall_s']:.0f} s",
          file=sys.stderr)
    return 0
