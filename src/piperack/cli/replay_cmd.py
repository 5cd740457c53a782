"""`piperack replay BAG_DIR [--rate R] [--topics REGEX ...] [--namespace NS]`: republish a bag onto ROS
topics with its clock."""
from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

from piperack.cli.main import refuse
from piperack.core.config import ConfigError


def check_arguments(args: argparse.Namespace) -> None:
    """ConfigError naming the argument that cannot be replayed: the bag, a --topics regex, --namespace."""
    from piperack import interface
    from piperack.bag.analyze import bag_info
    bag_info(args.bag)
    for pattern in args.topics:
        try:
            re.compile(pattern)
        except re.error as exc:
            raise ConfigError(f'--topics {pattern!r}: not a regular expression: {exc}') from None
    if args.namespace is not None:
        try:
            interface.check_namespace(args.namespace)
        except ValueError as exc:
            raise ConfigError(f'--namespace: {exc}') from None
    if args.rate < 0:
        raise ConfigError(f'--rate {args.rate:g}: must be >= 0')


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog='piperack replay', description=__doc__)
    ap.add_argument('bag', type=Path, help='rosbag2 directory (MCAP storage)')
    ap.add_argument('--rate', type=float, default=1.0, help='speed relative to the recording (0: no pacing)')
    ap.add_argument('--topics', nargs='*', default=[],
                    help='regexes of the recorded topics to replay (default: all)')
    ap.add_argument('--namespace', metavar='NS',
                    help='publish every topic under ROS namespace NS instead of the recorded one ("/": the '
                    'root), e.g. /rover2: /rover1/plant/truth of a bag recorded under /rover1 is replayed '
                    'as /rover2/plant/truth')
    ap.add_argument('--wait', type=float, default=1.0,
                    help='seconds to wait after creating the publishers, for subscribers to discover them')
    ap.add_argument('--subscribers', type=int, default=0, metavar='N',
                    help='before the first message, wait until every topic has N matched subscribers '
                    '(e.g. 1 with a recorder that must record everything; at most --subscriber-timeout s)')
    ap.add_argument('--subscriber-timeout', type=float, default=30.0,
                    help='seconds --subscribers may wait before the replay fails naming the topics')
    ap.add_argument('--linger', type=float, default=1.0,
                    help='seconds to keep the publishers alive at the end (latched topics, last samples)')
    args = ap.parse_args(argv)
    check_arguments(args)   # before starting ROS: a typo fails at once
    import rclpy

    from piperack.bag.replay import replay
    from piperack.runtime.dds import use_discovery_profile
    use_discovery_profile()
    rclpy.init()
    node = rclpy.create_node('piperack_replay')
    try:
        # Publishers are created inside replay(); discovery runs in the middleware's own threads.
        sent = replay(node, args.bag, rate=args.rate, topics=args.topics, wait_s=args.wait,
                      subscribers=args.subscribers, subscriber_timeout_s=args.subscriber_timeout,
                      namespace=args.namespace)
        time.sleep(args.linger)
    except KeyboardInterrupt:
        return 130
    except TimeoutError as exc:
        print(f'piperack replay: {exc}', file=sys.stderr)
        return 1
    except ValueError as exc:  # two recorded topics re-rooted onto one name
        return refuse('piperack replay', exc)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    for topic, n in sorted(sent.items()):
        print(f'{topic}: {n}')
    return 0
