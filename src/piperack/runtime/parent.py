"""A node process started by the launcher waits for its start and ends with it (Linux).

Start: the launcher checks that its ROS domain is free (DISCOVERY_S of listening) while its nodes
import their libraries; each node then waits, before joining the domain (rclpy.init), for one byte
on a pipe the launcher holds (START_FD_ENV names the read end): the launcher writes one per node once
the domain is found free, or closes the pipe unwritten to refuse the run, and a node reading the end
of the pipe leaves without ever having joined the domain.

The launcher is the nodes' supervisor: it stops them at the end of a run, on a failure and on Ctrl-C.
Killed itself (SIGKILL, the OOM killer), it can stop nothing, and its nodes would run on unsupervised:
the plant stepping, the recorder's bag never closed.  So each node started by the launcher asks the
kernel for SIGTERM when its parent exits, which every node handles as a clean stop (the recorder closes
its bag).  A node started by hand (``ros2 run``-style) is no one's child of this kind and is unaffected.

Exit: once a node's work is over (its stop, or its failure), it has SHUTDOWN_DEADLINE_S to leave.  A
teardown that hangs (the middleware's participant, a library's finaliser) would otherwise leave it
running with no one to stop it after a lost launcher; past the deadline the stacks of its threads go
to its log (faulthandler's ``Timeout (0:00:10)!`` and the tracebacks) and it exits with status 1.
"""
from __future__ import annotations

import ctypes
import faulthandler
import os
import signal
from typing import Mapping

LAUNCHER_PID_ENV = 'PIPERACK_LAUNCHER_PID'
START_FD_ENV = 'PIPERACK_START_FD'
_PR_SET_PDEATHSIG = 1   # linux/prctl.h
SHUTDOWN_DEADLINE_S = 10.0


def end_with_launcher(env: Mapping[str, str] = os.environ) -> bool:
    """When ``env`` names this process's launcher (LAUNCHER_PID_ENV), SIGTERM to this process once the
    launcher exits; if it already has (this process was re-parented before the request), SIGTERM now.
    Returns whether the request was made; OSError when the kernel refuses it."""
    launcher = env.get(LAUNCHER_PID_ENV)
    if not launcher:
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
        errno = ctypes.get_errno()
        raise OSError(errno, f'prctl(PR_SET_PDEATHSIG): {os.strerror(errno)}')
    if os.getppid() != int(launcher):   # the launcher died between our fork and the request
        os.kill(os.getpid(), signal.SIGTERM)
    return True


def wait_for_start(env: Mapping[str, str] = os.environ) -> bool:
    """When ``env`` names the launcher's start pipe (START_FD_ENV), block until the launcher starts the
    run (True) or refuses it or is gone (False: the pipe ended unwritten); True at once otherwise."""
    fd = env.get(START_FD_ENV)
    if not fd:
        return True
    try:
        return os.read(int(fd), 1) == b'1'
    finally:
        os.close(int(fd))


def leave_within(seconds: float = SHUTDOWN_DEADLINE_S) -> None:
    """From now on this process has ``seconds`` to exit: past that, the stacks of its threads are written
    to stderr and it exits with status 1 (module text).  Armed at the start of a node's teardown."""
    faulthandler.dump_traceback_later(seconds, exit=True)
