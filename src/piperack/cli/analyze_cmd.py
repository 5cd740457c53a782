"""`piperack analyze BAG_DIR [--out DIR] [--plan PLAN.json]`: metrics.json, the paper's figures and report.md.

All from one bag; the parameter changes of its /parameter_events are marked on the time-series figures,
listed in report.md and parameter_changes.json, and printed one line each.  ``--png DIR`` also writes
the README's two pictures there (PNGS): a frame of the video with the probe pressing hardest, and
Fig. 9 (`make figures` draws them from a full Case-2 run).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

# The README's pictures, as --png writes them (docs/img/).
PRESSING, FORCE = 'case2_pressing.png', 'case2_fig9_force.png'
PNGS = (PRESSING, FORCE)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog='piperack analyze', description=__doc__)
    ap.add_argument('bag', type=Path, help='rosbag2 directory (MCAP storage)')
    ap.add_argument('--out', type=Path, help='output directory (default: BAG_DIR/../analysis_<bag name>)')
    ap.add_argument('--plan', type=Path, help='the planner\'s plan.json (`piperack plan`), for the potential '
                    'map (default: plan.json in BAG_DIR or its parent)')
    ap.add_argument('--video', action='store_true', help='also write run.mp4 (run.gif without an encoder): the '
                    'sagittal plane, theta and the force at real speed (docs/VIEWING.md)')
    ap.add_argument('--fps', type=float, default=25.0, help='frames per second of the video (default 25)')
    ap.add_argument('--png', type=Path, metavar='DIR', help=f'also write {PRESSING} (the video\'s frame with the '
                    f'probe pressing hardest) and {FORCE} (Fig. 9) to DIR: the README\'s pictures (docs/img)')
    args = ap.parse_args(argv)
    from piperack.bag.analyze import analyze, bag_info, plot_force, read_bag
    from piperack.cli.main import refuse
    from piperack.core.config import check_output_dir
    bag_info(args.bag)   # the bag first: the default --out is named after it
    out = check_output_dir(args.out or args.bag.parent / f'analysis_{args.bag.name}', '--out')
    if args.png is not None:
        from piperack.bag.video import check_drawable, pressing_time, write_still
        png = check_output_dir(args.png, '--png')
        data = read_bag(args.bag)
        try:   # refused before anything is written
            check_drawable(data, args.bag)
            at = pressing_time(data, args.bag)
        except ValueError as exc:
            return refuse('piperack analyze', exc)
    result, changes = analyze(args.bag, out, args.plan)
    if args.png is not None:
        print(f'png: {write_still(args.bag, png / PRESSING, at, data)}')
        png.mkdir(parents=True, exist_ok=True)
        plot_force(data, png / FORCE)
        print(f'png: {png / FORCE}')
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
