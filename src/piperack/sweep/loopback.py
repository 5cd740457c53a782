"""A Dask cluster of separate processes on loopback, as ``dask scheduler`` / ``dask worker`` start one.

For the tests and the benchmark of ``--address``: the scheduler and each worker are their own process
(the engine's own command line), every port chosen by the OS (``--port 0``; the scheduler writes its
address to a scheduler file).  Leaving the context stops them (SIGTERM, then SIGKILL).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

START_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 10.0


def _env() -> dict[str, str]:
    """This process's environment with this package importable by the workers."""
    src = str(Path(__file__).resolve().parents[2])
    path = os.pathsep.join(p for p in (src, os.environ.get('PYTHONPATH')) if p)
    return {**os.environ, 'PYTHONPATH': path}


def _stop(procs: list[subprocess.Popen]) -> None:
    for proc in reversed(procs):          # the workers first: they would wait for a lost scheduler
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    for proc in procs:
        try:
            proc.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextmanager
def loopback_cluster(workdir: Path, workers: int = 2) -> Iterator[str]:
    """Start a scheduler and ``workers`` single-threaded workers; yields the scheduler's address once
    every worker has joined.  Their output goes to ``workdir``/cluster.log."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    scheduler_file = workdir / 'scheduler.json'
    scheduler_file.unlink(missing_ok=True)
    log = open(workdir / 'cluster.log', 'w')
    common = dict(env=_env(), stdout=log, stderr=subprocess.STDOUT, cwd=workdir)
    dask = [sys.executable, '-m', 'dask']
    procs = [subprocess.Popen(dask + ['scheduler', '--host', '127.0.0.1', '--port', '0', '--no-dashboard',
                                      '--scheduler-file', str(scheduler_file)], **common)]
    try:
        address = _wait_address(procs[0], scheduler_file, workdir / 'cluster.log')
        for _ in range(workers):
            procs.append(subprocess.Popen(dask + ['worker', address, '--nthreads', '1', '--no-nanny',
                                                  '--no-dashboard', '--host', '127.0.0.1'], **common))
        from distributed import Client
        with Client(address, timeout='30s') as client:
            client.wait_for_workers(workers, timeout=START_TIMEOUT_S)
        yield address
    finally:
        _stop(procs)
        log.close()


def _wait_address(scheduler: subprocess.Popen, scheduler_file: Path, log: Path) -> str:
    deadline = time.monotonic() + START_TIMEOUT_S
    while True:
        if scheduler.poll() is not None:
            raise RuntimeError(f'dask scheduler exited ({scheduler.returncode}):\n{log.read_text()}')
        if time.monotonic() > deadline:
            raise RuntimeError(f'dask scheduler gave no address within {START_TIMEOUT_S:.0f} s')
        try:
            return json.loads(scheduler_file.read_text())['address']
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            time.sleep(0.1)
