"""What the scheduling tests share (tests/runtime/test_scheduling.py, tests/launch/test_realtime_scheduling.py):
a process without the privilege a user lacks, and a bounded wait."""
from __future__ import annotations

import resource
import shutil
import time
from typing import Callable

import pytest


def unprivileged() -> list[str]:
    """A command prefix without CAP_SYS_NICE and CAP_IPC_LOCK (a container without them, or a user)."""
    setpriv = shutil.which('setpriv')
    if setpriv is None:
        pytest.skip('setpriv (util-linux) is not installed')
    return [setpriv, '--inh-caps=-sys_nice,-ipc_lock', '--bounding-set=-sys_nice,-ipc_lock', '--']


def no_rtprio() -> None:
    """preexec_fn: RLIMIT_RTPRIO 0 and a 64 KiB RLIMIT_MEMLOCK, a user's defaults without limits.conf entries."""
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    resource.setrlimit(resource.RLIMIT_MEMLOCK, (64 * 1024, 64 * 1024))


def wait_until(predicate: Callable[[], bool], timeout_s: float) -> bool:
    """Whether ``predicate`` became true within ``timeout_s`` (a bound on a wait, not a measurement)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()
