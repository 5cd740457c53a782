"""Start-up benchmark: the wall and CPU time of short runs, and each process's share of the CPU.

``piperack run SCENARIO --duration 0.1`` (ten control steps: the run is almost all start-up and
teardown) for Case 1 (MPC, arm controller, plant) and Case 2 with a bag (planner, MPC, arm controller,
plant, recorder), in rounds that alternate the two.  Per run: the launcher's wall time, the CPU time
(user + system) of it and everything under it (its rusage: the launcher reaps the nodes), and per
process the CPU read from /proc every 20 ms until it exits (a lower bound: the last 20 ms of each
process are not seen).  The Case-2 arm controller builds its whole-arm reference at its first step,
most of its CPU.  Medians over the rounds; the machine's speed drifts, so compare two trees only by
running this from both, interleaved.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from piperack import interface, resources
from piperack.bench.timing import bench_main, machine
from piperack.runtime.procfs import process_cpu_s

DOMAIN = 98
POLL_S = 0.02
SCENARIOS = {'case1': ('case1_stabilization.yaml', False), 'case2_with_bag': ('case2_inspection.yaml', True)}
MODULE_NODES = {module: node for node, module in interface.NODE_MODULES.items()}


def _children() -> dict[int, list[int]]:
    tree: dict[int, list[int]] = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat') as f:
                    ppid = int(f.read().rsplit(')', 1)[1].split()[1])
            except OSError:
                continue
            tree.setdefault(ppid, []).append(int(entry))
    return tree


def _name(pid: int, root: int) -> str | None:
    """'launcher' for the root, the node's name for a node process, None for anything else."""
    if pid == root:
        return 'launcher'
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            args = f.read().decode(errors='replace').split('\0')
    except OSError:
        return None
    return next((MODULE_NODES[a] for a in args if a in MODULE_NODES), None)


def one_run(scenario: str, bag: bool, workdir: Path) -> dict:
    """Wall [s], total CPU [s] and CPU [s] per process of one 0.1 s run."""
    cmd = [sys.executable, '-m', 'piperack.cli.main', 'run', str(resources.config_path(scenario)),
           '--duration', '0.1', '--run-dir', str(workdir / 'run'), '--domain-id', str(DOMAIN), '--quiet',
           *(('--bag-dir', str(workdir / 'bags')) if bag else ())]
    before, t0 = os.times(), time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    seen: dict[int, tuple[str, float]] = {}
    while proc.poll() is None:
        tree, todo = _children(), [proc.pid]
        while todo:
            pid = todo.pop()
            todo.extend(tree.get(pid, ()))
            name = seen[pid][0] if pid in seen else _name(pid, proc.pid)
            if name is not None:
                try:
                    seen[pid] = (name, process_cpu_s(pid))
                except OSError:
                    pass
        time.sleep(POLL_S)
    wall = time.monotonic() - t0
    err = proc.stderr.read().decode(errors='replace') if proc.stderr else ''
    if proc.returncode != 0:
        raise RuntimeError(f'{" ".join(cmd)} exited {proc.returncode}: {err[-600:]}')
    after = os.times()   # the launcher, reaped here, and through it every node it reaped
    per_process: dict[str, float] = {}
    for name, cpu in seen.values():
        per_process[name] = per_process.get(name, 0.0) + cpu
    cpu_s = after.children_user + after.children_system - before.children_user - before.children_system
    return {'wall_s': wall, 'cpu_s': cpu_s, 'per_process': per_process}


def run(quick: bool = False) -> dict:
    rounds = 2 if quick else 5
    samples: dict[str, list[dict]] = {name: [] for name in SCENARIOS}
    with tempfile.TemporaryDirectory(prefix='startup_bench_') as tmp:
        for i in range(rounds):
            for name, (scenario, bag) in SCENARIOS.items():
                samples[name].append(one_run(scenario, bag, Path(tmp) / f'{name}-{i}'))
    out: dict = {'machine': machine(), 'duration_s': 0.1, 'rounds': rounds}
    for name, runs in samples.items():
        processes = sorted({p for r in runs for p in r['per_process']})
        out[name] = {'scenario': SCENARIOS[name][0], 'bag': SCENARIOS[name][1],
                     'wall_s_median': float(np.median([r['wall_s'] for r in runs])),
                     'cpu_s_median': float(np.median([r['cpu_s'] for r in runs])),
                     'cpu_s_per_process_median': {p: float(np.median([r['per_process'].get(p, 0.0) for r in runs]))
                                                  for p in processes}}
    return out


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'startup_bench', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
