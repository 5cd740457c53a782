"""`piperack analyze BAG_DIR [--out DIR] [--plan PLAN.json]`: metrics.json, the paper's figures and report.md.

All from one bag; the parameter changes of its /parameter_events are marked on the time-series figures,
listed in report.md and parameter_changes.json, and printed one line each.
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
    ap.add_argument('--video', action='store_true', help='also write run.mp4 (run.gif without an encoder): the '
                    'sagittal plane, theta and the force at real speed (docs/VIEWING.md)')
    ap.add_argument('--fps', type=float, default=25.0, help='frames per second of the video (default 25)')
    args = ap.parse_args(argv)
    from piperack.bag.analyze import analyze, bag_info
    from piperack.cli.main import refuse
    from piperack.core.config import check_output_dir
    bag_info(args.bag)   # the bag first: the default --out is named after it
    out = check_output_dir(args.out or args.bag.parent / f'analysis_{args.bag.name}', '--out')
    result, changes = analyze(args.bag, out, args.plan)
    if args.video:
        from piperack.bag.video import write_video
        try:
            print(f'video: {write_video(args.bag, out, args.fps)}')
        except ValueError as exc:
            return refuse('piperack analyze', exc)
    print(json.dumps(result, indent=2, sort_keys=True))
    for change in changes:
        print(f'parameter change at t = {change.t:.3f} s: {change.label}')
    print(f'report: {out / "report.md"}')
    return 0
