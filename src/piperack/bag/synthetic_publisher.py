"""Publishes the synthetic run (piperack.bag.synthetic) onto ROS topics: a stand-in system for tests
and benchmarks of the recorder.

    python -m piperack.bag.synthetic_publisher --duration 3 --speed 1 --every 1 --report sent.json

Publishes raw CDR bytes (``Publisher.publish(bytes)``) with the contract's QoS (latched planner topics),
paced so that ``speed`` sim seconds pass per wall second (0: as fast as possible).  It starts once
``--wait-subscribers`` subscriptions (the recorder) have matched every topic, and writes the count
and the wall time of every /clock it sent to ``--report``.
"""
from __future__ import annotations

import argparse
import json
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from piperack.bag import synthetic
from piperack.bag.recorder import message_class
from piperack.runtime.dds import use_discovery_profile

LATCHED_TOPICS = ('/planner/path', '/planner/ee_trajectory')


def qos_for(topic: str) -> QoSProfile:
    latched = topic in LATCHED_TOPICS
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1 if latched else 10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--duration', type=float, default=3.0, help='sim seconds to publish')
    ap.add_argument('--speed', type=float, default=1.0, help='sim seconds per wall second (0: no pacing)')
    ap.add_argument('--every', type=int, default=1, help='bulky topics at 100 Hz / EVERY')
    ap.add_argument('--wait-subscribers', type=int, default=1)
    ap.add_argument('--timeout', type=float, default=20.0, help='bound on the wait for subscribers [s]')
    ap.add_argument('--report', required=True)
    args = ap.parse_args(argv)
    messages = synthetic.serialized(synthetic.synthetic_run(duration_s=args.duration, slow_every=args.every))
    use_discovery_profile()
    rclpy.init()
    node = rclpy.create_node('synthetic_publisher')
    try:
        pubs = {}
        for _, topic, typ, _ in messages:
            if topic not in pubs:
                pubs[topic] = node.create_publisher(message_class(typ), topic, qos_for(topic))
        deadline = time.monotonic() + args.timeout
        while any(p.get_subscription_count() < args.wait_subscribers for p in pubs.values()):
            if time.monotonic() > deadline:
                missing = [t for t, p in pubs.items() if p.get_subscription_count() < args.wait_subscribers]
                raise SystemExit(f'synthetic_publisher: no subscriber on {missing} after {args.timeout} s')
            rclpy.spin_once(node, timeout_sec=0.05)
        counts = {t: 0 for t in pubs}
        clock_wall: list[tuple[int, int]] = []
        start = time.monotonic()
        for stamp, topic, _, data in messages:
            if args.speed > 0:
                delay = start + stamp * 1e-9 / args.speed - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            pubs[topic].publish(data)
            counts[topic] += 1
            if topic == '/clock':
                clock_wall.append((stamp, time.time_ns()))
        with open(args.report, 'w') as f:
            json.dump({'counts': counts, 'clock_wall_ns': clock_wall,
                       'wall_s': time.monotonic() - start}, f)
        time.sleep(0.5)  # let reliable writers deliver their last samples before the process ends
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
