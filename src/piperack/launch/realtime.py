"""The launcher's part of a realtime run's scheduling (piperack.runtime.scheduling).

Before any node starts it says, in one line each, what the kernel will not grant (real-time priority
without the privilege for it) and whether RT throttling is off; during the run the launcher itself is
an observer (nice ``observer_nice``: it collects the record); afterwards the summary records per node
what was asked and what was granted, from the nodes' /diagnostics.
"""
from __future__ import annotations

import os
from contextlib import contextmanager
from typing import Callable, Iterator, Mapping

from piperack import interface
from piperack.interface import RealtimeScheduling, RunParams
from piperack.runtime import scheduling

GRANT_KEYS = ('scheduling_asked', 'scheduling_granted', 'scheduling_refused', 'memory_locked', 'gc_frozen',
              'rt_time_limit_s')


def active(params: RunParams) -> RealtimeScheduling | None:
    """The run's scheduling request, None when it asks for none (lockstep, or policy ``other``)."""
    if params.mode != 'realtime' or params.realtime.policy == 'other':
        return None
    return params.realtime


def preflight(params: RunParams, say: Callable[[str], None]) -> None:
    """One line for each thing the kernel will refuse or leave unguarded, before any node starts."""
    request = active(params)
    if request is None:
        return
    highest = max(getattr(request.priorities, node) for node in interface.CONTROL_PATH)
    refused = scheduling.refusals_expected(request, highest)
    if refused:
        say(f'REAL-TIME SCHEDULING NOT GRANTED: {"; ".join(refused)}; the run goes on best-effort '
            f'(summary.json: scheduling). {scheduling.GRANT_HINT[0].upper()}{scheduling.GRANT_HINT[1:]}')
    throttling = scheduling.rt_throttling()
    if throttling is not None:
        say(f'warning: {throttling}')


@contextmanager
def launcher_priority(params: RunParams) -> Iterator[dict[str, str]]:
    """The launcher at the observers' nice value for the run (its threads, rclpy's included), its own
    again afterwards; yields its grant's key-values for the summary."""
    request = active(params)
    if request is None:
        yield {}
        return
    before = os.getpriority(os.PRIO_PROCESS, 0)
    fields = {'scheduling_asked': f'nice {request.observer_nice}'}
    try:
        scheduling.set_nice(request.observer_nice)
        fields['scheduling_granted'] = f'nice {request.observer_nice}'
    except OSError as exc:
        fields.update(scheduling_granted=f'nice {before}', scheduling_refused=f'nice: {scheduling.reason(exc)}')
    try:
        yield fields
    finally:
        try:
            scheduling.set_nice(before)
        except OSError:   # lowering back is always permitted; raising back may not be: keep what it is
            pass


def grants(statuses: Mapping[str, Mapping[str, str]], launcher: Mapping[str, str]) -> dict[str, dict[str, str]]:
    """node -> the scheduling key-values of its last status (``statuses``: node -> values), and the
    launcher's own."""
    out = {node: {k: values[k] for k in GRANT_KEYS if k in values} for node, values in statuses.items()}
    out = {node: fields for node, fields in out.items() if fields}
    if launcher:
        out[interface.LAUNCHER] = dict(launcher)
    return out
