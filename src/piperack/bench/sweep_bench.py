"""Sweep scaling: cases per minute with 1 and 2 workers locally and through a 2-worker scheduler.

The workload is the same in every mode: ``cases`` Case 1 runs of ``duration`` s of sim time, each from
its own theta_0 (all held, so every case runs to its end and costs the same).  Modes:

- ``serial``: :func:`piperack.sweep.case.run_case` in a loop in this process (no engine: the floor);
- ``local_1``, ``local_2``: a Dask LocalCluster of 1 / 2 single-threaded worker processes;
- ``cluster_2``: ``dask scheduler`` + 2 x ``dask worker`` as separate processes on loopback, through
  the scheduler's address (what ``--address`` does).

The rate counts from the first submission to the last row, the cluster already up (its start-up, a
few seconds once per sweep, is reported apart); ``over_local_1`` is each rate over the 1-worker rate.
Run it under ``nice``: the machine is shared.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from piperack import resources
from piperack.bench.timing import bench_main, machine
from piperack.sweep import engine
from piperack.sweep.case import STATUS_OK, CaseTask, run_case
from piperack.sweep.loopback import loopback_cluster

CASE1 = 'case1_stabilization.yaml'


def workload(cases: int, duration: float) -> list[CaseTask]:
    """``cases`` Case 1 runs from theta_0 in [-0.15, 0.15] rad, ``duration`` s each."""
    scenario = str(resources.config_path(CASE1))
    out = []
    for i, theta in enumerate(np.linspace(-0.15, 0.15, cases)):
        t = repr(float(round(theta, 6)))
        out.append(CaseTask(i, f'bench{i}', {'theta_0': float(t)}, scenario,
                            (f'run.duration={duration!r}', f'plant.initial_theta={t}', f'scenario.initial_theta={t}'),
                            600.0))
    return out


def _timed(run) -> tuple[float, list[dict]]:
    rows: list[dict] = []
    t0 = time.perf_counter()
    run(rows.append)
    return time.perf_counter() - t0, rows


def _result(mode: str, workers: int, wall: float, rows: list[dict], startup: float | None) -> dict:
    ok = sum(r['status'] == STATUS_OK for r in rows)
    return {'mode': mode, 'workers': workers, 'cases': len(rows), 'ok': ok, 'wall_s': wall,
            'cases_per_min': 60.0 * len(rows) / wall, 'startup_s': startup,
            'case_wall_median_s': float(np.median([r['wall_s'] for r in rows]))}


def measure(cases: int, duration: float) -> list[dict]:
    tasks = workload(cases, duration)
    out = []
    run_case(tasks[0])  # warm this process's imports and files, as a worker's first case does
    wall, rows = _timed(lambda add: [add(run_case(t)) for t in tasks])
    out.append(_result('serial', 1, wall, rows, None))
    for workers in (1, 2):
        t0 = time.perf_counter()
        client, cluster = engine.connect(workers, None)
        startup = time.perf_counter() - t0
        try:
            wall, rows = _timed(lambda add: engine.run_on(client, tasks, add))
        finally:
            client.close()
            cluster.close()
        out.append(_result(f'local_{workers}', workers, wall, rows, startup))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        with loopback_cluster(Path(tmp), workers=2) as address:
            client, _ = engine.connect(2, address)
            startup = time.perf_counter() - t0
            try:
                wall, rows = _timed(lambda add: engine.run_on(client, tasks, add))
            finally:
                client.close()
        out.append(_result('cluster_2', 2, wall, rows, startup))
    base = next(r['cases_per_min'] for r in out if r['mode'] == 'local_1')
    for r in out:
        r['over_local_1'] = r['cases_per_min'] / base
    return out


def run(quick: bool = False) -> dict:
    cases, duration = (4, 1.0) if quick else (12, 2.0)
    return {'machine': machine(), 'cases': cases, 'duration_s': duration, 'modes': measure(cases, duration)}


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'python -m piperack.bench.sweep_bench', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
