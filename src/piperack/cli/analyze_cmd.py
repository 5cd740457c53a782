"""`piperack analyze BAG_DIR [--out DIR] [--plan PLAN.json]`: metrics.json, the paper's figures and report.md.

All from one bag.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog='piperack analyze', description=__doc__)
    ap.add_argument('bag', type=Path, help='rosbag2 directory (MCAP storage)')
    ap.add_argument('--out', type=Path, help='output directory (default: BAG_DIR/../analysis_<bag name>)')
    ap.add_argument('--plan', type=Path, help='the planner\'s plan.json (`piperack plan`), for the potential '
                    'map (default: plan.json in BAG_DIR or its parent)')
    args = ap.parse_args(argv)
    from piperack.bag.analyze import analyze
    out = args.out or args.bag.parent / f'analysis_{args.bag.name}'
    result = analyze(args.bag, out, args.plan)
    print(json.dumps(result, indent=2, sort_keys=True))
    print(f'report: {out / "report.md"}')
    return 0
