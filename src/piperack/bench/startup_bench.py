"""Start-up benchmark: wall and CPU time of a short run, its nodes forked by the fork server or executed.

``piperack run config/case2_inspection.yaml --duration 0.1 --bag-dir ...`` (five nodes: planner, MPC,
arm controller, plant, recorder; ten control steps, so the run is almost all start-up and teardown),
in rounds that alternate the two ways of starting the nodes (piperack.launch.forkserver): forked from
the server that imported their libraries once, and executed as ``python -m <module>`` each
(``PIPERACK_FORK_NODES=0``).  Per run: the wall time of the launcher process and the CPU time (user +
system) of it and of every process under it (the rusage of the launcher, which reaps the fork server,
which reaps the nodes).  The Case-2 arm controller builds its whole-arm reference at the start (about
a third of the CPU either way): that part is the same in both columns.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from piperack import resources
from piperack.bench.timing import bench_main, machine
from piperack.launch.forkserver import FORK_ENV

DOMAIN = 98
MODES = {'forked': '1', 'executed': '0'}


def one_run(mode: str, workdir: Path, index: int) -> tuple[float, float]:
    """(wall [s], CPU [s] of the launcher and everything under it) of one short run."""
    cmd = [sys.executable, '-m', 'piperack.cli.main', 'run', str(resources.config_path('case2_inspection.yaml')),
           '--duration', '0.1', '--run-dir', str(workdir / f'{mode}-{index}'), '--bag-dir',
           str(workdir / f'bags-{mode}-{index}'), '--domain-id', str(DOMAIN), '--quiet']
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, env={**os.environ, FORK_ENV: MODES[mode]}, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.monotonic() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors='replace') if proc.stderr else ''
    if proc.returncode != 0:
        raise RuntimeError(f'{" ".join(cmd)} ({mode}) exited {proc.returncode}: {err[-600:]}')
    return wall, usage.ru_utime + usage.ru_stime


def run(quick: bool = False) -> dict:
    rounds = 2 if quick else 6
    samples: dict[str, dict[str, list[float]]] = {m: {'wall_s': [], 'cpu_s': []} for m in MODES}
    with tempfile.TemporaryDirectory(prefix='startup_bench_') as tmp:
        for i in range(rounds):
            for mode in MODES:
                wall, cpu = one_run(mode, Path(tmp), i)
                samples[mode]['wall_s'].append(wall)
                samples[mode]['cpu_s'].append(cpu)
    out: dict = {'machine': machine(), 'scenario': 'case2_inspection.yaml --duration 0.1 --bag-dir', 'rounds': rounds}
    for mode, series in samples.items():
        out[mode] = {f'{key}_{stat}': float(fn(values)) for key, values in series.items()
                     for stat, fn in (('median', np.median), ('min', np.min), ('max', np.max))}
    out['cpu_ratio_forked_to_executed'] = out['forked']['cpu_s_median'] / out['executed']['cpu_s_median']
    out['wall_ratio_forked_to_executed'] = out['forked']['wall_s_median'] / out['executed']['wall_s_median']
    return out


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'startup_bench', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
