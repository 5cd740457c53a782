"""CPU time from /proc against the kernel's own account of this process (os.times)."""
from __future__ import annotations

import os
import threading
import time

import pytest

from piperack.runtime.procfs import process_cpu_s, stat_cpu_s


def _burn(seconds: float) -> None:
    start = os.times()
    while (os.times().user + os.times().system) - (start.user + start.system) < seconds:
        pass


def test_process_cpu_is_the_kernels_account_of_user_and_system_time():
    _burn(0.2)
    before = os.times()
    measured = process_cpu_s(os.getpid())
    after = os.times()
    tick = 1.0 / os.sysconf('SC_CLK_TCK')
    assert before.user + before.system - tick <= measured <= after.user + after.system + tick


def test_a_thread_is_read_from_its_own_stat_file():
    # The thread burns by its own CPU clock: a burn by the process's clock would end early while
    # this thread's reads share the process, and the thread's file could stay below any bound.
    burnt = threading.Event()
    done = threading.Event()
    own: dict[str, float] = {}

    def work() -> None:
        own['tid'] = threading.get_native_id()
        start = time.thread_time()
        while time.thread_time() - start < 0.2:
            pass
        own['cpu_s'] = time.thread_time()
        burnt.set()
        done.wait()

    thread = threading.Thread(target=work, name='burner')
    thread.start()
    try:
        burnt.wait()
        measured = stat_cpu_s(f"/proc/self/task/{own['tid']}/stat")
        tick = 1.0 / os.sysconf('SC_CLK_TCK')
        # utime and stime are each whole ticks, truncated: their sum may lose up to two.
        assert own['cpu_s'] - 2 * tick <= measured <= own['cpu_s'] + tick
        assert measured <= process_cpu_s(os.getpid())
    finally:
        done.set()
        thread.join()


def test_a_gone_process_is_an_oserror():
    with pytest.raises(OSError):
        process_cpu_s(2 ** 22 + 1)   # above the kernel's pid_max limit
