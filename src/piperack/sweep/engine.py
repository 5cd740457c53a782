"""Running the cases on Dask distributed: a local cluster of worker processes, or an existing scheduler.

Locally: a ``LocalCluster`` of N single-threaded worker processes (one case at a time each: a case is
one Python thread of PyBullet and OSQP, so threads would only contend for the GIL).  With ``address``:
the scheduler that ``dask scheduler`` started, with workers from ``dask worker`` (or dask-jobqueue, or
any Dask deployment); the workers must import this package and read the base scenario at the same path.

A worker that dies mid-case (a crash of the physics engine) is not given the case again
(``allowed-failures`` 0 on the local scheduler): the case is a row with the error.
"""
from __future__ import annotations

import logging
import math
import socket
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, TextIO

import dask
from distributed import Client, LocalCluster, as_completed
from distributed.comm import get_address_host_port

from piperack.core.config import ConfigError
from piperack.sweep.case import STATUS_OK, STATUS_REFUSED, CaseTask, lost_row, run_case

Row = dict[str, Any]


@dataclass
class Progress:
    """One line of progress: cases done, held / fell / failed (/ refused before the start), rate and the
    estimated time left."""

    total: int
    already: int = 0                      # finished before this call (--resume)
    stream: TextIO = sys.stderr
    min_interval_s: float = 5.0           # between plain lines when not on a terminal
    counts: dict[str, int] = field(default_factory=lambda: {'held': 0, 'fell': 0, 'failed': 0, 'refused': 0})
    done: int = 0
    t0: float = field(default_factory=time.monotonic)
    _last: float = -math.inf

    def update(self, row: Row) -> None:
        self.done += 1
        if row.get('status') == STATUS_REFUSED:
            self.counts['refused'] += 1
        elif row.get('status') != STATUS_OK:
            self.counts['failed'] += 1
        else:
            self.counts['fell' if row.get('fell') else 'held'] += 1
        self.show()

    def line(self) -> str:
        elapsed = time.monotonic() - self.t0
        finished = self.already + self.done
        left = self.total - finished
        rate = self.done / elapsed * 60.0 if elapsed > 0 and self.done else None
        eta = f'~{_duration(left / rate * 60.0)} left' if rate else 'time left unknown'
        width = 24
        bar = '#' * int(width * finished / self.total) if self.total else ''
        c = self.counts
        return (f'[{bar:<{width}}] {finished}/{self.total} cases  held {c["held"]}  fell {c["fell"]}  '
                f'failed {c["failed"]}{f"  refused {c[STATUS_REFUSED]}" if c[STATUS_REFUSED] else ""}  '
                f'{rate or 0:.1f}/min  {_duration(elapsed)} elapsed, {eta}')

    def show(self, final: bool = False) -> None:
        now = time.monotonic()
        tty = self.stream.isatty()
        if tty:
            self.stream.write('\r' + self.line() + ('\n' if final else ''))
        elif final or now - self._last >= self.min_interval_s:
            self.stream.write(self.line() + '\n')
            self._last = now
        self.stream.flush()


def _duration(seconds: float) -> str:
    s = int(round(seconds))
    return f'{s // 3600}h{s % 3600 // 60:02d}m' if s >= 3600 else f'{s // 60}m{s % 60:02d}s'


def local_cluster(workers: int) -> LocalCluster:
    """``workers`` single-threaded worker processes on loopback, no dashboard."""
    with dask.config.set({'distributed.scheduler.allowed-failures': 0}):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host='127.0.0.1',
                            dashboard_address=None, silence_logs=logging.ERROR)


def scheduler_client(address: str) -> Client:
    """A client of the Dask scheduler at ``address``; ConfigError naming ``--address`` when the address is
    not one, nothing listens there (refused at once: a Client alone retries for its whole timeout) or the
    Client fails within its timeout.  A port that accepts and never answers keeps the Client waiting."""
    try:
        host, port = get_address_host_port(address)
        socket.create_connection((host, port), timeout=5.0).close()
        return Client(address, timeout='30s')
    except (ValueError, OSError) as exc:
        raise ConfigError(f'--address {address}: no Dask scheduler answers there ({exc})') from exc


def connect(workers: int, address: str | None) -> tuple[Client, LocalCluster | None]:
    """A client of the scheduler at ``address``, else of a new local cluster (also returned, to close)."""
    if address is not None:
        return scheduler_client(address), None
    cluster = local_cluster(workers)
    return Client(cluster), cluster


def run_on(client: Client, tasks: Iterable[CaseTask], on_row: Callable[[Row], None]) -> None:
    """Run every task through ``client``; ``on_row`` gets each row as its case finishes (in this process)."""
    futures = {client.submit(run_case, task, pure=False, key=f'piperack-case-{task.index}-{task.key}-'
                             f'{time.time_ns()}'): task for task in tasks}
    for future in as_completed(futures):
        task = futures.pop(future)
        try:
            row = future.result()
        except Exception as exc:  # noqa: BLE001 - the worker died or the engine failed the task
            row = lost_row(task, exc)
        on_row(row)
        future.release()


def run_tasks(tasks: Iterable[CaseTask], workers: int, client: Client | None,
              on_row: Callable[[Row], None]) -> None:
    """Run every task through ``client`` (a scheduler's, left open), else on a new local cluster of
    ``workers`` processes, closed at the end."""
    tasks = list(tasks)
    if not tasks:
        return
    if client is not None:
        run_on(client, tasks, on_row)
        return
    client, cluster = connect(workers, None)
    try:
        run_on(client, tasks, on_row)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
