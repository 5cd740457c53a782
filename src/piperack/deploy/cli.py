"""`piperack deploy env|exec DEPLOYMENT.yaml HOST ...`: run a node with the DDS settings of its host.

``env`` prints the environment (``export K=V`` lines) for HOST; ``exec`` sets it and replaces itself
with the command after ``--``, e.g.::

    piperack deploy exec config/deployment.yaml plant_host -- plant_node --ros-args --params-file ...

Docker compose services and the multi-host test start every node this way, so one mechanism serves both.
"""
from __future__ import annotations

import argparse
import os
import shlex
import shutil
import sys
import tempfile
from pathlib import Path

from piperack.core.config import ConfigError, check_output_dir
from piperack.deploy.spec import dds_environment, load_deployment


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command: list[str] = []
    if '--' in argv:
        cut = argv.index('--')
        argv, command = argv[:cut], argv[cut + 1:]
    parser = argparse.ArgumentParser(prog='piperack deploy', description=__doc__.splitlines()[0])
    parser.add_argument('action', choices=('env', 'exec'))
    parser.add_argument('deployment', type=Path)
    parser.add_argument('host')
    parser.add_argument('--workdir', type=Path, help='where to write the Fast DDS profile '
                        '(default: a per-host directory under the system temp dir)')
    args = parser.parse_args(argv)
    try:
        deployment = load_deployment(args.deployment)
        workdir = check_output_dir(args.workdir or Path(tempfile.gettempdir()) / f'piperack-dds-{args.host}',
                                   '--workdir')
        env = dds_environment(deployment, args.host, workdir)
    except (ConfigError, KeyError) as exc:
        print(f'piperack deploy: {exc}', file=sys.stderr)
        return 2
    if args.action == 'env':
        for key, value in env.items():
            print(f'export {key}={shlex.quote(value)}')
        return 0
    if not command:
        parser.error('exec needs a command after --')
    program = shutil.which(command[0])
    if program is None:
        print(f'piperack deploy: command not found: {command[0]}', file=sys.stderr)
        return 127
    os.execve(program, command, {**os.environ, **env})
    return 0  # not reached
