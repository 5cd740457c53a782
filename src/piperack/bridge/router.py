"""`piperack zenoh-router`: a Zenoh router (an eclipse-zenoh session in router mode, no zenohd needed).

For multi-host monitoring: bridges and telemetry clients on other hosts connect to it; it routes data
and liveliness tokens between them.  It runs until SIGINT/SIGTERM.
"""
from __future__ import annotations

import argparse
import signal
import sys
import threading

from piperack.bridge.config import check_endpoint
from piperack.bridge.session import open_session, session_config

DEFAULT_LISTEN = 'tcp/127.0.0.1:7447'


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='piperack zenoh-router', description=__doc__.splitlines()[0])
    parser.add_argument('--listen', action='append', metavar='ENDPOINT',
                        help=f'endpoint to listen on, repeatable (default {DEFAULT_LISTEN}; loopback only)')
    parser.add_argument('--connect', action='append', default=[], metavar='ENDPOINT',
                        help='another router to connect to, repeatable')
    parser.add_argument('--config', default='', metavar='JSON5',
                        help="zenoh's own configuration file (access control: users/passwords, TLS)")
    return parser


def run(listen: tuple[str, ...], connect: tuple[str, ...], config_file: str,
        stop: threading.Event) -> int:
    """Open the router session, print its zid and endpoints, serve until ``stop`` is set."""
    session = open_session(session_config('router', listen, connect, config_file=config_file))
    try:
        print(f'zenoh router {session.zid()} listening on {", ".join(listen)}', flush=True)
        stop.wait()
    finally:
        session.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    listen = tuple(args.listen or [DEFAULT_LISTEN])
    try:
        for option, endpoints in (('--listen', listen), ('--connect', args.connect)):
            for endpoint in endpoints:
                try:
                    check_endpoint(endpoint)
                except ValueError as exc:
                    raise ValueError(f'{option}: {exc}') from None
        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        return run(listen, tuple(args.connect), args.config, stop)
    except ValueError as exc:
        print(f'piperack zenoh-router: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
