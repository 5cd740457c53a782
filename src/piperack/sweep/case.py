"""One case of a sweep on a worker: an in-process lockstep run, always returned as a row.

The row holds the case's identity and axis values, every summary metric (nested ones flattened with
``_``: ``force_rmse_N_3``, ``mpc_solve_ms_median``), the wall time and a status: ``ok``, ``refused``
(infeasible, refused before the start as ``piperack run`` refuses it: its one line in ``error``),
``error`` (the run raised: the exception in ``error``) or ``timeout`` (the case's wall time limit was
reached).
"""
from __future__ import annotations

import json
import os
import socket
import time
import traceback
from dataclasses import dataclass
from typing import Any, Mapping

STATUS_OK = 'ok'
STATUS_ERROR = 'error'
STATUS_TIMEOUT = 'timeout'
STATUS_REFUSED = 'refused'     # refused before the start: infeasible (the binding constraint in ``error``)
# Columns of every row before the axes and the metrics.
ID_COLUMNS = ('case', 'case_key', 'status', 'error', 'wall_s', 'worker', 'set')
# Summary entries that are not metrics of the run (the row has them as its own columns).
NOT_METRICS = frozenset({'scenario', 'overrides'})


@dataclass(frozen=True)
class CaseTask:
    """What a worker needs to run one case (plain data: it travels to remote workers pickled)."""

    index: int
    key: str
    values: dict[str, Any]
    scenario: str                 # base scenario path, as the worker sees it
    assignments: tuple[str, ...]
    time_limit_s: float


def flatten(summary: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Scalar columns from a summary: nested mappings joined with ``_``, lists as JSON text."""
    out: dict[str, Any] = {}
    for name, value in summary.items():
        if not prefix and name in NOT_METRICS:
            continue
        column = f'{prefix}{name}'
        if isinstance(value, Mapping):
            out.update(flatten(value, f'{column}_'))
        elif isinstance(value, (list, tuple)):
            out[column] = json.dumps(value)
        else:
            out[column] = value
    return out


def base_row(task: CaseTask, status: str, error: str | None, wall_s: float) -> dict[str, Any]:
    row: dict[str, Any] = {'case': task.index, 'case_key': task.key, 'status': status, 'error': error,
                           'wall_s': wall_s, 'worker': f'{socket.gethostname()}:{os.getpid()}',
                           'set': ' '.join(f'--set {a}' for a in task.assignments)}
    row.update(task.values)
    return row


def run_case(task: CaseTask) -> dict[str, Any]:
    """Run the case in this process; never raises for a failing run (the row says what happened)."""
    from piperack.launch.feasibility import InfeasibleCase
    from piperack.launch.inprocess import run_inprocess

    t0 = time.perf_counter()
    try:
        result = run_inprocess(task.scenario, list(task.assignments), time_limit_s=task.time_limit_s)
    except InfeasibleCase as exc:
        return base_row(task, STATUS_REFUSED, str(exc), time.perf_counter() - t0)
    except TimeoutError as exc:
        return base_row(task, STATUS_TIMEOUT, str(exc), time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - any failure of a case is its row, never a lost sweep
        where = traceback.extract_tb(exc.__traceback__)[-1]
        error = f'{type(exc).__name__}: {exc} ({os.path.basename(where.filename)}:{where.lineno})'
        return base_row(task, STATUS_ERROR, error, time.perf_counter() - t0)
    row = base_row(task, STATUS_OK, None, time.perf_counter() - t0)
    row.update(flatten(result.summary))
    return row


def lost_row(task: CaseTask, exc: BaseException) -> dict[str, Any]:
    """The row of a case whose worker did not return (it died, or the engine failed the task)."""
    return base_row(task, STATUS_ERROR, f'{type(exc).__name__}: {exc}', float('nan'))
