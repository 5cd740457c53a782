"""`piperack foxglove [--port 8765] [--address A] [--allow-parameters]`: the Foxglove live view beside a running graph.

Starts foxglove_node (piperack.nodes.foxglove_node) in this ROS domain (`--rate HZ`: its updates per
second): a Foxglove WebSocket server of the robot, its transforms, the scene and the time series
(docs/VIEWING.md), read-only unless --allow-parameters: the running control nodes' ROS 2 parameters, to
read and set (the graph is live, so they are the nodes' own; a bag is opened in Foxglove itself, without
this server).  `piperack run --foxglove [PORT] [--allow-parameters]` starts the same node with a run.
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
    ap.add_argument('--allow-parameters', action='store_true', help='offer the control nodes\' ROS 2 parameters '
                    'to Foxglove\'s Parameters panel, to read and set (default: read-only)')
    args = ap.parse_args(argv)
    check_arguments(args)   # before ROS starts; an address it cannot serve on is the node's one-line refusal
    from piperack.nodes.foxglove_node import main as node_main
    ros = ['--ros-args', '-p', f'port:={args.port}', '-p', f'address:={args.address}', '-p', f'rate_hz:={args.rate}',
           '-p', f'allow_parameters:={str(args.allow_parameters).lower()}']
    if args.namespace:
        ros += ['-r', f'__ns:=/{args.namespace.strip("/")}']
    return node_main(ros)
