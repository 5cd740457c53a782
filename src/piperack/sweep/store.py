"""The results table of a sweep under its output directory.

Every finished case is written at once as its own Parquet file ``rows/case-<index>-<key>.parquet``
(written to a temporary name and renamed, so a file is whole or absent): a sweep killed at any moment
keeps every case that had finished.  At the end the rows are gathered, sorted by case index, into
``results.parquet`` (and ``results.csv`` on request) and the row files removed.  ``sweep.json`` holds the
spec's fingerprint: a resumed sweep must be the same sweep.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from piperack.core.config import ConfigError

RESULTS = 'results.parquet'
RESULTS_CSV = 'results.csv'
ROWS = 'rows'
META = 'sweep.json'


class StoreError(ConfigError):
    """The output directory holds another sweep (or one that --resume was not asked for)."""


def _write_atomic_table(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def _concat(tables: list[pa.Table]) -> pa.Table:
    return pa.concat_tables(tables, promote_options='permissive') if tables else pa.table({})


@dataclass
class ResultStore:
    out: Path

    @property
    def rows_dir(self) -> Path:
        return self.out / ROWS

    def open(self, fingerprint: str, spec: str, resume: bool) -> None:
        """Prepare ``out`` for the sweep with ``fingerprint``; a directory holding rows needs ``resume``
        and the same fingerprint (StoreError otherwise)."""
        meta = self.out / META
        has_rows = (self.out / RESULTS).exists() or any(self.rows_dir.glob('*.parquet'))
        if meta.exists():
            old = json.loads(meta.read_text())
            if old.get('fingerprint') != fingerprint and (has_rows or resume):
                raise StoreError(f'{self.out}: holds another sweep ({old.get("spec")}, its cases or base '
                                 f'scenario differ from {spec}): choose another --out')
        if has_rows and not resume:
            raise StoreError(f'{self.out}: holds the results of a sweep: --resume to finish it, or choose '
                             f'another --out')
        self.rows_dir.mkdir(parents=True, exist_ok=True)
        meta.write_text(json.dumps({'spec': spec, 'fingerprint': fingerprint}, indent=2) + '\n')

    def append(self, row: Mapping[str, Any]) -> Path:
        """Write one finished case."""
        path = self.rows_dir / f'case-{int(row["case"]):06d}-{row["case_key"]}.parquet'
        _write_atomic_table(pa.Table.from_pylist([dict(row)]), path)
        return path

    def table(self) -> pa.Table:
        """Every row written so far, one per case, sorted by case index."""
        tables = []
        if (self.out / RESULTS).exists():
            tables.append(pq.read_table(self.out / RESULTS))
        tables += [pq.read_table(p) for p in sorted(self.rows_dir.glob('case-*.parquet'))]
        table = _concat(tables)
        if table.num_rows == 0:
            return table
        keys = table.column('case_key').to_pylist()
        last = {k: i for i, k in enumerate(keys)}          # a case written twice: its latest row
        table = table.take(sorted(last.values()))
        return table.sort_by('case')

    def finished(self) -> set[str]:
        """Keys of the cases with a row."""
        table = self.table()
        return set(table.column('case_key').to_pylist()) if table.num_rows else set()

    def consolidate(self, csv: bool = False) -> pa.Table:
        """Gather the rows into results.parquet (and results.csv), remove the row files."""
        table = self.table()
        _write_atomic_table(table, self.out / RESULTS)
        for path in self.rows_dir.glob('case-*.parquet'):
            path.unlink()
        if csv:
            tmp = self.out / f'.{RESULTS_CSV}.tmp'
            pacsv.write_csv(table, tmp)
            os.replace(tmp, self.out / RESULTS_CSV)
        return table


def read_results(out: Path) -> pa.Table:
    """The table of a sweep directory (finished or not)."""
    return ResultStore(Path(out)).table()
