"""`piperack foxglove [--port 8765] [--address A] [--rate HZ]`: the Foxglove live view beside a running graph.

Starts foxglove_node (piperack.nodes.foxglove_node) in this ROS domain: a read-only Foxglove WebSocket
server of the robot, its transforms, the scene and the time series (docs/VIEWING.md).  `piperack run
--foxglove [PORT]` starts the same node with a run.
"""
from __future__ import annotations

import argparse

from piperack import interface
from piperack.core.config import ConfigError


def check_arguments(args: argparse.Namespace) -> None:
    """ConfigError naming the argument the server cannot start with."""
    if not 0 <= args.port <= 65535:
        raise ConfigError(f'--port {args.port}: not a TCP port (0..65535; 0: any free one)')
    if not args.rate > 0:
        raise ConfigError(f'--rate {args.rate:g}: must be > 0')
    try:
        interface.check_namespace(args.namespace)
    except ValueError as exc:
        raise ConfigError(f'--namespace: {exc}') from None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='piperack foxglove', description=__doc__.splitlines()[0])
    ap.add_argument('--port', type=int, default=8765, help='WebSocket port (default 8765; 0: any free one)')
    ap.add_argument('--address', default='127.0.0.1', help='interface to listen on (0.0.0.0: every one)')
    ap.add_argument('--rate', type=float, default=30.0, help='updates per second per channel (default 30)')
    ap.add_argument('--namespace', default='', help='the run\'s namespace (e.g. robot1)')
    args = ap.parse_args(argv)
    check_arguments(args)   # before ROS starts; an address it cannot serve on is the node's one-line refusal
    from piperack.nodes.foxglove_node import main as node_main
    ros = ['--ros-args', '-p', f'port:={args.port}', '-p', f'address:={args.address}', '-p', f'rate_hz:={args.rate}']
    if args.namespace:
        ros += ['-r', f'__ns:=/{args.namespace.strip("/")}']
    return node_main(ros)
