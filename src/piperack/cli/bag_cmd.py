"""`piperack bag augment BAG [--out DIR] [--urdf FILE]`: a copy of a bag with the 3D viewer's topics.

A bag recorded before the recorder wrote them gains ``/robot_description``, ``/tf_static``, ``/tf``,
``/rack/markers`` and ``/rack/probe_force`` (docs/VIEWING.md); the input is never touched and the output
appears only complete.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from piperack.cli.main import refuse
from piperack.core.config import check_input_file, check_output_dir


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
    from piperack.bag.analyze import bag_info
    from piperack.bag.viewer import augment
    bag_info(args.bag)
    out = check_output_dir(args.out or args.bag.with_name(f'{args.bag.name}_viz'), '--out')
    if args.urdf is not None:
        check_input_file(args.urdf, '--urdf')
    try:
        counts = augment(args.bag, out, args.urdf)
    except (ValueError, OSError) as exc:
        return refuse('piperack bag augment', exc)
    print(f'wrote {out}: ' + ', '.join(f'{t} {n}' for t, n in sorted(counts.items())))
    return 0
