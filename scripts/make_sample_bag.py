#!/usr/bin/env python3
"""Make the committed sample bag the analysis tests use, and its expected metrics.

    scripts/make_sample_bag.py OUT_BAG_DIR                      # deterministic synthetic run
    scripts/make_sample_bag.py OUT_BAG_DIR --source RUN_BAG --start 8 --duration 10 --every 10

With ``--source`` it excerpts a recorded bag: every message of the labelled topics, /clock and
/diagnostics in [start, start + duration) of sim time, one in ``--every`` of the bulky ones
(/joint_states, /rover/odom, ...) and the latched /planner/* messages whatever their time; the run's
plan.json is copied when it sits in or beside the source bag.  Writes OUT_BAG_DIR (zstd chunks) and
OUT_BAG_DIR.metrics.json = the metrics ``piperack analyze`` must reproduce.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from piperack import resources
from piperack.bag import analyze, synthetic
from piperack.bag.recorder import TYPESTORE, BagRecorder, qos_profile
from piperack.core.case2 import plan_case2, plan_to_json

KEEP_ALL = ('/clock', '/plant/truth', '/mpc/status', '/arm/status', '/diagnostics')
LATCHED = ('/planner/path', '/planner/ee_trajectory')
RELIABLE = qos_profile(history=1, depth=10, reliability=1, durability=2)
LATCHED_QOS = qos_profile(history=1, depth=1, reliability=1, durability=1)


def synthetic_messages(plan: dict):
    run = synthetic.synthetic_run(waypoints_yz=[w[1:] for w in plan['waypoints']])
    for t_ns, topic, typ, data in synthetic.serialized(run):
        yield t_ns, topic, typ, data, [LATCHED_QOS if topic in LATCHED else RELIABLE]


def excerpt_messages(source: Path, start_s: float, duration_s: float, every: int):
    from rosbags.highlevel import AnyReader
    lo, hi = int(start_s * 1e9), int((start_s + duration_s) * 1e9)
    seen: dict[str, int] = {}
    with AnyReader([source], default_typestore=TYPESTORE) as reader:
        for conn, stamp, raw in reader.messages():
            qos = conn.ext.offered_qos_profiles
            if conn.topic in LATCHED:
                yield stamp, conn.topic, conn.msgtype, bytes(raw), qos
                continue
            if not lo <= stamp < hi:
                continue
            k = seen[conn.topic] = seen.get(conn.topic, -1) + 1
            if conn.topic in KEEP_ALL or k % every == 0:
                yield stamp, conn.topic, conn.msgtype, bytes(raw), qos


def case2_plan() -> dict:
    """The Case-2 plan of config/case2_inspection.yaml, as the planner writes it to plan.json."""
    return plan_to_json(plan_case2(resources.config_path('case2_inspection.yaml'), {}))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('out', type=Path)
    ap.add_argument('--source', type=Path, help='recorded bag to excerpt (default: synthetic run)')
    ap.add_argument('--start', type=float, default=0.0, help='excerpt start [s sim time]')
    ap.add_argument('--duration', type=float, default=10.0, help='excerpt length [s]')
    ap.add_argument('--every', type=int, default=10, help='keep 1 in N of the bulky topics')
    args = ap.parse_args(argv)
    if args.out.exists():
        shutil.rmtree(args.out)
    plan = None if args.source else case2_plan()
    messages = (excerpt_messages(args.source, args.start, args.duration, args.every) if args.source
                else synthetic_messages(plan))
    custom = {'scenario': f'excerpt of {args.source.name}' if args.source else 'synthetic Case-2 shape',
              'seed': '7'}
    # One checkpoint at the end: fewer, larger zstd chunks keep the committed sample small.
    with BagRecorder(args.out, custom_data=custom, compress=True, record_wall_clock=False,
                     checkpoint_period_ns=2 ** 62) as rec:
        for stamp, topic, typ, data, qos in messages:
            rec.add_topic(topic, typ, qos)
            rec.write(topic, data, stamp_ns=stamp)
    if args.source is not None:
        plan = analyze.load_plan(args.source)
    if plan is not None:
        (args.out / 'plan.json').write_text(json.dumps(plan) + '\n')
    result = analyze.bag_metrics(analyze.read_bag(args.out))
    expected = args.out.with_name(args.out.name + '.metrics.json')
    expected.write_text(json.dumps(result, indent=2, sort_keys=True) + '\n')
    size = sum(f.stat().st_size for f in args.out.iterdir())
    print(f'{args.out}: {size / 1024:.0f} KiB, expected metrics in {expected}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
