"""`piperack telemetry`: remote monitoring over Zenoh (no ROS needed); see piperack.bridge.telemetry, and
piperack.bridge.fleet for ``--fleet`` (one row per robot on the router mesh)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from piperack.bridge import fleet
from piperack.bridge.config import check_endpoint
from piperack.bridge.session import open_session, session_config
from piperack.bridge.telemetry import TelemetryClient, stream
from piperack.core.config import check_output_file


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='piperack telemetry',
        description='Subscribe to a piperack (or zenoh-bridge-ros2dds) bridge over Zenoh and decode its '
                    'topics: live table by default.')
    parser.add_argument('--connect', action='append', required=True, metavar='ENDPOINT',
                        help='bridge or router endpoint, e.g. tcp/127.0.0.1:7447 (repeatable)')
    parser.add_argument('--mode', choices=('client', 'peer'), default='client')
    parser.add_argument('--topic', action='append', default=[], metavar='NAME',
                        help='topic to show, e.g. /joint_states (repeatable; default: all)')
    parser.add_argument('--fleet', action='store_true',
                        help='one row per robot seen on the router mesh (<robot>/plant/truth, '
                             '<robot>/diagnostics): state running / fell / stale with its age')
    parser.add_argument('--stale-after', type=float, default=fleet.DEFAULT_STALE_AFTER_S, metavar='S',
                        help=f'--fleet: a robot without ground truth for S seconds is stale '
                             f'(default {fleet.DEFAULT_STALE_AFTER_S:g})')
    parser.add_argument('--count', type=int, default=0, help='exit after N decoded samples (0: run on)')
    parser.add_argument('--timeout', type=float, default=0.0, help='exit after S seconds (0: never)')
    output = parser.add_mutually_exclusive_group()
    output.add_argument('--json', action='store_true', help='one JSON line per sample on stdout')
    output.add_argument('--plot', action='store_true', help='live matplotlib plot')
    parser.add_argument('--plot-file', default='', metavar='PNG', help='save the plot at exit')
    parser.add_argument('--config', default='', metavar='JSON5',
                        help="zenoh's own configuration file (user/password, TLS)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.fleet and (args.topic or args.count):
            raise ValueError('--fleet shows every robot: --topic and --count do not apply')
        if not args.stale_after > 0.0:
            raise ValueError(f'--stale-after must be positive, got {args.stale_after:g}')
        for endpoint in args.connect:
            check_endpoint(endpoint)
        if args.plot_file:
            check_output_file(Path(args.plot_file), '--plot-file')
        session = open_session(session_config(args.mode, (), tuple(args.connect), config_file=args.config))
    except ValueError as exc:
        print(f'piperack telemetry: {exc}', file=sys.stderr)
        return 2
    mode = 'json' if args.json else 'plot' if args.plot else 'table'
    try:
        if args.fleet:
            return fleet.watch(lambda on_event, on_truth: fleet.FleetMonitor(session, args.stale_after, on_event,
                                                                             on_truth),
                               mode, args.timeout, plot_file=args.plot_file, live_plot=args.plot)
        return stream(lambda on_sample, on_event: TelemetryClient(session, tuple(args.topic), on_sample,
                                                                  on_event),
                      mode, args.count, args.timeout, plot_file=args.plot_file, live_plot=args.plot)
    except KeyboardInterrupt:
        return 0
    finally:
        session.close()


if __name__ == '__main__':
    sys.exit(main())
