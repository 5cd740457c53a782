"""`piperack bag augment BAG [--out DIR] [--urdf FILE]`: a copy of a bag with the 3D viewer's topics.

A bag recorded before the recorder wrote them gains ``/robot_description``, ``/tf_static``, ``/tf``,
``/rack/markers`` and ``/rack/probe_force`` (docs/VIEWING.md); the input is never touched and the output
appears only complete.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog='piperack bag', description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest='command', required=True)
    aug = sub.add_parser('augment', help="copy BAG with the 3D viewer's topics added (docs/VIEWING.md)")
    aug.add_argument('bag', type=Path, help='the bag directory (rosbag2, MCAP)')
    aug.add_argument('--out', type=Path, help='the new bag directory (default: BAG_viz beside BAG)')
    aug.add_argument('--urdf', type=Path, help='the robot\'s URDF (default: the one the plant loads)')
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    from piperack.bag.viewer import augment
    if not (args.bag / 'metadata.yaml').is_file():
        print(f'piperack bag augment: {args.bag}: not a bag directory (no metadata.yaml)', file=sys.stderr)
        return 2
    out = args.out or args.bag.with_name(f'{args.bag.name}_viz')
    try:
        counts = augment(args.bag, out, args.urdf)
    except (ValueError, OSError) as exc:
        print(f'piperack bag augment: {exc}', file=sys.stderr)
        return 2
    print(f'wrote {out}: ' + ', '.join(f'{t} {n}' for t, n in sorted(counts.items())))
    return 0
