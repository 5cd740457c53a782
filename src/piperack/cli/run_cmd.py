"""`piperack run SCENARIO.yaml`: the distributed system, every node its own process (docs/SYSTEM.md)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from piperack import resources
from piperack.core.config import ConfigError
from piperack.launch import report
from piperack.launch.run import EXIT_CONFIG, RunOptions, progress_printer, run


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog='piperack run', description=__doc__.splitlines()[0])
    ap.add_argument('scenario', type=Path, help='scenario file (ROS 2 parameter YAML), e.g. '
                    'config/case2_inspection.yaml')
    ap.add_argument('--set', dest='overrides', action='append', default=[], metavar='KEY=VALUE',
                    help='override a scenario value, e.g. --set mpc.use_arm_force=false (repeatable)')
    ap.add_argument('--set-at', dest='changes', action='append', default=[], metavar='T:KEY=VALUE',
                    help='change a live parameter at sim time T [s], e.g. --set-at '
                    '30:scenario.force_reference.levels_N=[3.0,7.0,9.0] (repeatable; docs/INTERFACES.md "Parameters")')
    ap.add_argument('--mode', choices=('lockstep', 'realtime'), help='time mode (default: the scenario\'s, '
                    'lockstep unless it says otherwise)')
    ap.add_argument('--duration', type=float, help='simulated duration [s] (default: the scenario\'s)')
    ap.add_argument('--bag-dir', type=Path, help='record the run to a rosbag2 (MCAP) under this directory')
    ap.add_argument('--bridge', type=Path, nargs='?', const=resources.config_path('zenoh_bridge.yaml'),
                    metavar='FILE', help='also run the Zenoh bridge (its block from FILE, default '
                    'config/zenoh_bridge.yaml; --set zenoh_bridge_node.bridge.KEY=... adjusts it)')
    ap.add_argument('--foxglove', type=int, nargs='?', const=8765, metavar='PORT',
                    help='also serve the run live to Foxglove on ws://127.0.0.1:PORT (default 8765; docs/VIEWING.md)')
    ap.add_argument('--allow-parameters', action='store_true',
                    help='with --foxglove: offer the control nodes\' ROS 2 parameters to Foxglove\'s Parameters '
                    'panel, to read and set (default: the live view is read-only)')
    ap.add_argument('--run-dir', type=Path, help='output directory (default: runs/<scenario>-<time>)')
    ap.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID of the run (default: 90..101 from the process id)')
    ap.add_argument('--deployment', type=Path, help='multi-host run: the deployment file placing nodes on hosts '
                    '(docs/DEPLOYMENT.md); with --host, start only that host\'s nodes with its DDS settings')
    ap.add_argument('--host', help='this computer\'s host name in the deployment')
    ap.add_argument('--restart', action='append', default=[], metavar='NODE',
                    help='start NODE again when it dies mid-run (mpc_node, arm_controller_node, planner_node, '
                    'zenoh_bridge_node; repeatable)')
    ap.add_argument('--namespace', default='', metavar='NS',
                    help='run every node and topic under /NS (e.g. robot1: /robot1/joint_states)')
    ap.add_argument('--quiet', action='store_true', help='no progress output')
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    options = RunOptions(scenario=args.scenario, overrides=args.overrides, changes=args.changes, mode=args.mode,
                         duration=args.duration, bag_dir=args.bag_dir, bridge=args.bridge, run_dir=args.run_dir,
                         domain_id=args.domain_id, deployment=args.deployment, host=args.host,
                         restart=tuple(args.restart), namespace=args.namespace, foxglove=args.foxglove,
                         allow_parameters=args.allow_parameters,
                         progress=None if args.quiet else progress_printer(sys.stdout),
                         say=(lambda s: None) if args.quiet else (lambda s: print(s, flush=True)))
    return execute(options, 'piperack run')


def execute(options: RunOptions, prog: str) -> int:
    """Run, print the results table and the summary's path; the exit status of the run (2 for a bad
    scenario or override, reported on stderr under ``prog``)."""
    try:
        result = run(options)
    except ConfigError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return EXIT_CONFIG
    print(report.table(result.summary))
    print(f'summary: {result.run_dir / "summary.json"}')
    if result.exit_code:
        print(f'{prog}: {result.message}', file=sys.stderr)
    return result.exit_code
