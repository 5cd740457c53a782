"""Realtime latency benchmark, cyclictest-style: the whole Case 2 at 100 Hz on the wall clock, as
``piperack run config/case2_inspection.yaml --mode realtime --bridge --bag-dir DIR`` does it, per variant.

Variants: the run's scheduling (``fifo``: piperack's real-time scheduling, docs/SYSTEM.md; ``other``:
every process at normal scheduling), ``fifo`` without ``mlockall`` or without ``gc.freeze`` (each
measure kept only if it shows), 0, 1 or 2 CPU hogs (``python -c 'while True: pass'`` at normal
priority, started before the run and stopped after it), and the Foxglove live view on or off.

Per variant, from the run's own record (summary.json, series.npz) and its bag:
- deadline misses (share of the periods);
- ``period_late_ms``: how late each state went out against its period's deadline (the period's jitter);
- ``schedule_slip_s``: how far sim time fell behind wall time (a late period moves the schedule on);
- ``command_wait_ms``: state published -> both commands in, the plant's view (from step 1 on);
  each as min, median, p99, max and a histogram (bins in ms);
- the paper's claims (fall, constraint violations, force RMSE per plateau, min arm-pipe distance);
- completeness (``lost``): samples the bag lost (the recorder's ``messages_lost`` plus ``sequence_gaps``),
  /plant/truth samples missing from the bag and from the launcher's record against the periods the
  plant stepped;
- CPU per period of each process.
"""
from __future__ import annotations

import json
import socket
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from piperack import resources
from piperack.bench.timing import bench_main, machine
from piperack.launch.run import load_series

SCENARIO = 'case2_inspection.yaml'
DOMAIN = 93
BINS_MS = (0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0, float('inf'))
HOG = 'while True: pass'
PERIOD_S = 0.01   # the scenario's control period (mpc.sample_time)


@dataclass(frozen=True)
class Variant:
    policy: str
    hogs: int = 0
    foxglove: bool = False
    lock_memory: bool = True
    freeze_gc: bool = True

    @property
    def name(self) -> str:
        parts = [self.policy, f'{self.hogs} hog{"s" if self.hogs != 1 else ""}']
        parts += ['foxglove'] * self.foxglove + ['no mlockall'] * (not self.lock_memory)
        parts += ['no gc.freeze'] * (not self.freeze_gc)
        return ', '.join(parts)

    def overrides(self) -> list[str]:
        return [f'run.realtime.policy={self.policy}', f'run.realtime.lock_memory={str(self.lock_memory).lower()}',
                f'run.realtime.freeze_gc={str(self.freeze_gc).lower()}']


FULL = (Variant('other'), Variant('fifo'), Variant('fifo', lock_memory=False), Variant('fifo', freeze_gc=False),
        Variant('fifo', hogs=1), Variant('fifo', hogs=2), Variant('fifo', foxglove=True), Variant('other', hogs=1))
QUICK = (Variant('other'), Variant('fifo'), Variant('fifo', hogs=1))


def distribution(values: np.ndarray) -> dict:
    """min, median, p99, max [ms] and a histogram over BINS_MS of the finite values."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return {'n': 0}
    counts, _ = np.histogram(v, bins=BINS_MS)
    return {'n': int(v.size), 'min': float(v.min()), 'median': float(np.median(v)),
            'p99': float(np.percentile(v, 99)), 'max': float(v.max()),
            'histogram': {f'{lo:g}-{hi:g}': int(c) for lo, hi, c in zip(BINS_MS[:-1], BINS_MS[1:], counts)}}


def bag_completeness(bag_root: Path) -> dict:
    """What the bag lost, from its metadata (the recorder's own counts) and its /plant/truth count."""
    metadata = next(bag_root.rglob('metadata.yaml'), None)
    if metadata is None:
        return {'error': f'no bag under {bag_root}'}
    info = yaml.safe_load(metadata.read_text())['rosbag2_bagfile_information']
    custom = info.get('custom_data') or {}
    counts = {t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']}
    gaps = json.loads(custom.get('sequence_gaps', '{}'))
    return {'messages_lost': int(custom.get('messages_lost', 0)), 'sequence_gaps': int(sum(gaps.values())),
            'gaps_by_topic': gaps, 'truth_messages': counts.get('/plant/truth')}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


def run_variant(variant: Variant, duration: float, workdir: Path) -> dict:
    run_dir, bag_dir = workdir / 'run', workdir / 'bag'
    cmd = [sys.executable, '-m', 'piperack.cli.main', 'run', str(resources.config_path(SCENARIO)), '--quiet',
           '--mode', 'realtime', '--duration', str(duration), '--domain-id', str(DOMAIN), '--run-dir', str(run_dir),
           '--bridge', '--bag-dir', str(bag_dir)]
    for override in variant.overrides():
        cmd += ['--set', override]
    if variant.foxglove:
        cmd += ['--foxglove', str(free_port())]
    hogs = [subprocess.Popen([sys.executable, '-c', HOG]) for _ in range(variant.hogs)]
    try:
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              timeout=duration * 10 + 180)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    if not (run_dir / 'summary.json').exists():
        return {'error': f'piperack run exited {proc.returncode}: {proc.stdout[-800:]}'}
    s = json.loads((run_dir / 'summary.json').read_text())
    truth = load_series(run_dir / 'series.npz')['truth']
    steps = s.get('steps') or 0
    # The periods the plant stepped, from the newest truth sample's time: the record's own count misses
    # what the launcher lost.
    stepped = int(round(float(np.max(truth['t'])) / PERIOD_S)) + 1 if len(truth.get('t', ())) else 0
    bag = bag_completeness(bag_dir)
    return {
        'exit': proc.returncode, 'run_error': s.get('error'),   # the launcher's reason when it failed
        'steps': steps, 'deadline_misses': s.get('deadline_misses'),
        'miss_share': (s.get('deadline_misses') or 0) / steps if steps else None,
        'period_late_ms': distribution(truth.get('period_late_ms', np.array([]))),
        'schedule_slip_s': s.get('schedule_slip_s'),
        # From step 1 on: the wait of step 0 is the start handshake (the controllers' start-up).
        'command_wait_ms': distribution(truth.get('command_wait_ms', np.array([]))[2:]),
        'fell': s.get('fell'), 'constraint_violations': s.get('constraint_violations'),
        'force_rmse_N': s.get('force_rmse_N'), 'min_obstacle_distance_m': s.get('min_obstacle_distance_m'),
        'theta_ss_error_rad': s.get('theta_ss_error_rad'), 'unplanned_contacts': s.get('unplanned_contacts'),
        'launcher_record': s.get('samples'), 'stepped': stepped, 'bag': bag,
        'lost': {'bag': bag.get('messages_lost', 0) + bag.get('sequence_gaps', 0) if 'error' not in bag else None,
                 'bag_truth': stepped - (bag.get('truth_messages') or 0),
                 'record_truth': stepped - len(truth.get('t', ()))},
        'cpu_ms_per_step': s.get('cpu_ms_per_step'), 'scheduling': s.get('scheduling'),
    }


def run(quick: bool = False) -> dict:
    duration = 10.0 if quick else 43.5
    out: dict = {'benchmark': 'latency', 'scenario': SCENARIO, 'duration_s': duration, 'variants': {}}
    for variant in QUICK if quick else FULL:
        with tempfile.TemporaryDirectory(prefix='latency_bench_') as tmp:
            out['variants'][variant.name] = run_variant(variant, duration, Path(tmp))
    out['machine'] = machine()
    return out


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'piperack bench latency', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
