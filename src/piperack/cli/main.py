"""`piperack` command line: one entry point, one module per subcommand (imported on demand).

Bad input answers in one line: a subcommand raises ConfigError naming the argument and what is wrong
(a missing or malformed file, a file where a directory belongs, a bad value) before it writes anything,
and :func:`main` prints ``piperack COMMAND: message`` on stderr and exits 2, as argparse does for its
usage errors.
"""
from __future__ import annotations

import importlib
import sys

from piperack.core.config import ConfigError

EXIT_BAD_INPUT = 2

# name -> (module exposing main(argv) -> int, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    'model': ('piperack.cli.model_cmd', 'print the robot model summary and start-pose geometry'),
    'plan': ('piperack.cli.plan_cmd', 'plan the Case-2 E-E trajectory: plan.json + potential_map.png'),
    'plant': ('piperack.cli.plant_cmd', 'run the PyBullet plant alone (hold or zero torque), summary JSON'),
    'urdf': ('piperack.urdf', 'regenerate urdf/ from config/robot.yaml'),
    'bench': ('piperack.bench.suite', 'run the benchmarks and write JSON'),
    'main': ('piperack.cli.main_job', 'the main job of `make run`'),
    'run': ('piperack.cli.run_cmd', 'run a scenario: every node its own process, summary.json'),
    'sweep': ('piperack.cli.sweep_cmd',
              'many seeded in-process runs over a grid or Monte Carlo, on Dask: table and report'),
    'assist': ('piperack.cli.assist_cmd', 'wheel torque needed to hold the rover, with and without the arm\'s help'),
    'analyze': ('piperack.cli.analyze_cmd', 'metrics, the paper\'s figures and a report from a bag'),
    'bag': ('piperack.cli.bag_cmd', 'bag tools: `bag augment BAG` adds the 3D viewer\'s topics to an old bag'),
    'foxglove': ('piperack.cli.foxglove_cmd', 'the Foxglove live view: a read-only WebSocket server of a run'),
    'replay': ('piperack.cli.replay_cmd', 'republish a bag onto ROS topics with /clock'),
    'deploy': ('piperack.deploy.cli', 'run a node with the DDS settings of its host (multi-host)'),
    'telemetry': ('piperack.cli.telemetry_cmd', 'remote monitoring over Zenoh: live table, JSON lines, plot'),
    'zenoh-router': ('piperack.cli.router_cmd', 'a Zenoh router for multi-host monitoring'),
}


def _usage() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = ['usage: piperack COMMAND [ARGS...]', '', 'commands:']
    lines += [f'  {name:<{width}}  {help_}' for name, (_, help_) in sorted(COMMANDS.items())]
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ('-h', '--help'):
        print(_usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f'piperack: unknown command "{name}"\n\n{_usage()}', file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    try:
        return int(module.main(rest) or 0)
    except ConfigError as exc:
        return refuse(f'piperack {name}', exc)


def refuse(prog: str, reason: object) -> int:
    """Say why ``prog`` refuses its input, in one line on stderr; the exit status of bad input."""
    print(f'{prog}: {" ".join(str(reason).split())}', file=sys.stderr)
    return EXIT_BAD_INPUT


if __name__ == '__main__':
    sys.exit(main())
