"""CPU time from /proc against the kernel's own account of this process (os.times)."""
from __future__ import annotations

import os
import threading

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
    done = threading.Event()
    tid: list[int] = []

    def work() -> None:
        tid.append(threading.get_native_id())
        _burn(0.2)
        done.wait()

    thread = threading.Thread(target=work, name='burner')
    thread.start()
    try:
        while not tid or stat_cpu_s(f'/proc/self/task/{tid[0]}/stat') < 0.15:
            pass
        assert stat_cpu_s(f'/proc/self/task/{tid[0]}/stat') <= process_cpu_s(os.getpid())
    finally:
        done.set()
        thread.join()


def test_a_gone_process_is_an_oserror():
    with pytest.raises(OSError):
        process_cpu_s(2 ** 22 + 1)   # above the kernel's pid_max limit
