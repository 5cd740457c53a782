"""A whole sweep: spec -> cases -> engine -> table -> report (``piperack sweep``)."""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import pyarrow as pa
from distributed import Client

from piperack.sweep import engine, report
from piperack.sweep.case import CaseTask
from piperack.sweep.spec import SweepSpec
from piperack.sweep.store import ResultStore


@dataclass(frozen=True)
class SweepResult:
    table: pa.Table
    ran: int            # cases run by this call
    skipped: int        # cases already finished (--resume)
    wall_s: float
    report: Path


def tasks(spec: SweepSpec, skip: set[str] = frozenset()) -> list[CaseTask]:
    """The spec's cases not in ``skip`` (case keys), as worker tasks."""
    return [CaseTask(c.index, c.key, c.values, str(spec.base), c.assignments, spec.time_limit_s)
            for c in spec.cases() if c.key not in skip]


def run_sweep(spec: SweepSpec, out: Path, workers: int = 2, address: str | None = None,
              resume: bool = False, csv: bool = False, stream: TextIO = sys.stderr) -> SweepResult:
    """Run the cases of ``spec`` not yet in ``out`` and write results.parquet and report.md there.

    With ``address``, the scheduler is reached first: ConfigError, before anything is written, when none
    answers there."""
    client = engine.scheduler_client(address) if address is not None else None
    try:
        return _run(spec, Path(out), workers, address, client, resume, csv, stream)
    finally:
        if client is not None:
            client.close()


def _run(spec: SweepSpec, out: Path, workers: int, address: str | None, client: Client | None,
         resume: bool, csv: bool, stream: TextIO) -> SweepResult:
    out.mkdir(parents=True, exist_ok=True)
    store = ResultStore(out)
    store.open(spec.fingerprint(), str(spec.path), resume)
    done = store.finished()
    todo = tasks(spec, done)
    total = len(todo) + len(done)
    where = address or f'a local cluster of {workers} worker process{"es" if workers > 1 else ""}'
    stream.write(f'sweep: {total} cases of {spec.base.name}'
                 f'{f", {len(done)} already finished" if done else ""}; running {len(todo)} on {where}\n')
    progress = engine.Progress(total=total, already=len(done), stream=stream)
    t0 = time.monotonic()

    def on_row(row: dict) -> None:
        store.append(row)
        progress.update(row)

    engine.run_tasks(todo, workers, client, on_row)
    if todo:
        progress.show(final=True)
    table = store.consolidate(csv=csv)
    wall = time.monotonic() - t0
    path = report.write_report(spec, table, out)
    return SweepResult(table, len(todo), len(done), wall, path)
