"""CPU budget of one control period: process CPU per step of every node of Case 2 (lockstep).

Measured from outside, the same way for any source tree (this one and, with
``PIPERACK_REFERENCE_TREE=/path/to/an/older/checkout``, a reference beside it in the same run): the
benchmark starts ``piperack run config/case2_inspection.yaml`` with that tree's sources and polls
/proc for the CPU time (user + system, all threads) of each node process and of the launcher.  Two
runs per tree, of ``SHORT_S`` and ``LONG_S`` of sim time: the difference of their CPU divided by the
difference of their steps is the CPU per control step, without the start-up (model loads, the plan,
discovery).  Also the wall time of each long run (the lockstep run's real-time factor).  Columns
``<tree>_observers``: the same tree with the observers that stay on in a monitored run, the recorder
(``--bag-dir``, with its viewer topics where the tree writes them) and the Zenoh bridge (``--bridge``).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from piperack import resources
from piperack.bench.timing import bench_main, machine
from piperack.runtime.procfs import process_cpu_s

SHORT_S, LONG_S = 4.0, 16.0
QUICK_SHORT_S, QUICK_LONG_S = 2.0, 6.0
POLL_S = 0.2
LAUNCHER = 'piperack_launcher'
DOMAIN = 88


def _process_cpu(pid: int) -> tuple[str | None, float]:
    """(node name or 'piperack_launcher' or None, CPU seconds) of one process from /proc."""
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            argv = f.read().split(b'\0')
        cpu = process_cpu_s(pid)
    except OSError:
        return None, 0.0
    name = None
    for i, arg in enumerate(argv[:-1]):
        if arg == b'-m' and argv[i + 1].startswith(b'piperack.nodes.'):
            name = argv[i + 1].decode().rsplit('.', 1)[1]
        elif arg == b'-m' and argv[i + 1] == b'piperack.cli.main' and b'run' in argv:
            name = LAUNCHER
    return name, cpu


def _descendants(root: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat') as f:
                    ppid = int(f.read().rsplit(')', 1)[1].split()[1])
            except OSError:
                continue
            children.setdefault(ppid, []).append(int(entry))
    out, todo = set(), [root]
    while todo:
        pid = todo.pop()
        out.add(pid)
        todo.extend(children.get(pid, ()))
    return out


def run_case(tree: Path, duration: float, workdir: Path, domain: int, extra: tuple[str, ...] = ()) -> dict:
    """One lockstep Case-2 run of ``tree``'s sources (``extra``: more `piperack run` options); CPU seconds
    per process name, steps, wall time."""
    env = dict(os.environ, PYTHONPATH=str(tree / 'src'))
    run_dir = workdir / f'{tree.name}-{duration:g}-{domain}'
    cmd = [sys.executable, '-m', 'piperack.cli.main', 'run', str(tree / 'config' / 'case2_inspection.yaml'),
           '--duration', str(duration), '--run-dir', str(run_dir), '--domain-id', str(domain), '--quiet', *extra]
    last: dict[int, tuple[str, float]] = {}
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    output: list[str] = []
    reader = threading.Thread(target=lambda: output.extend(proc.stdout), daemon=True)
    reader.start()
    while proc.poll() is None:
        for pid in _descendants(proc.pid):
            name, cpu = _process_cpu(pid)
            if name is not None:
                last[pid] = (name, cpu)
        time.sleep(POLL_S)
    wall = time.monotonic() - t0
    reader.join(timeout=5.0)
    summary_file = run_dir / 'summary.json'
    if proc.returncode != 0 or not summary_file.exists():
        raise RuntimeError(f'{tree}: piperack run exited {proc.returncode}: {"".join(output)[-600:]}')
    summary = json.loads(summary_file.read_text())
    cpu: dict[str, float] = {}
    for name, c in last.values():
        cpu[name] = cpu.get(name, 0.0) + c
    return {'cpu_s': cpu, 'steps': int(summary['samples']['truth']), 'wall_s': wall,
            'real_time_factor': summary.get('real_time_factor')}


def _commit(tree: Path) -> str:
    """The tree's git commit (short), with '+' when it has uncommitted changes; '?' outside git."""
    try:
        head = subprocess.run(['git', '-C', str(tree), 'rev-parse', '--short', 'HEAD'], capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(['git', '-C', str(tree), 'status', '--porcelain', '--untracked-files=no'],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return '?'
    return head + ('+' if dirty else '')


def budget(tree: Path, a: dict, b: dict) -> dict:
    """CPU per control step [ms] of every process of ``tree`` from its short run ``a`` and long run ``b``
    (their difference: the start-up removed)."""
    steps = b['steps'] - a['steps']
    per_step = {n: 1e3 * (b['cpu_s'].get(n, 0.0) - a['cpu_s'].get(n, 0.0)) / steps
                for n in sorted(set(a['cpu_s']) | set(b['cpu_s']))}
    per_step['total'] = sum(per_step.values())
    return {'commit': _commit(tree), 'cpu_ms_per_step': per_step, 'steps': steps,
            'long_run_wall_s': b['wall_s'], 'long_run_real_time_factor': b['real_time_factor']}


def run(quick: bool = False) -> dict:
    """The columns' runs interleaved (short runs of every column, then the long ones, the columns in
    turn): the host's speed drifts by tens of percent over minutes, and a column measured after another
    would carry the drift as a difference."""
    short, long = (QUICK_SHORT_S, QUICK_LONG_S) if quick else (SHORT_S, LONG_S)
    trees = {'this': resources.share_dir()}
    reference = os.environ.get('PIPERACK_REFERENCE_TREE')
    if reference:
        trees['reference'] = Path(reference).resolve()
    out: dict = {'machine': machine(), 'scenario': 'case2_inspection.yaml (lockstep)',
                 'durations_s': [short, long], 'trees': {}}
    with tempfile.TemporaryDirectory(prefix='cpu_budget_') as tmp:
        columns = {}
        for key, tree in trees.items():
            columns[key] = (tree, ())
            columns[f'{key}_observers'] = (tree, ('--bag-dir', str(Path(tmp) / f'bags-{key}'), '--bridge'))
        runs: dict[str, list[dict]] = {key: [] for key in columns}
        for i, duration in enumerate((short, long)):
            for j, (key, (tree, extra)) in enumerate(columns.items()):
                runs[key].append(run_case(tree, duration, Path(tmp), DOMAIN + 2 * j + i, extra))
        for key, (tree, _) in columns.items():
            out['trees'][key] = budget(tree, *runs[key])
    return out


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'cpu_budget_bench', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
