"""A node process started by the launcher ends with it (Linux's parent-death signal, prctl(2)).

The launcher is the nodes' supervisor: it stops them at the end of a run, on a failure and on Ctrl-C.
Killed itself (SIGKILL, the OOM killer), it can stop nothing, and its nodes would run on unsupervised:
the plant stepping, the recorder's bag never closed.  So each node started by the launcher asks the
kernel for SIGTERM when its parent exits, which every node handles as a clean stop (the recorder closes
its bag).  A node started by hand (``ros2 run``-style) is no one's child of this kind and is unaffected.
"""
from __future__ import annotations

import ctypes
import os
import signal
from typing import Mapping

LAUNCHER_PID_ENV = 'PIPERACK_LAUNCHER_PID'
_PR_SET_PDEATHSIG = 1   # linux/prctl.h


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
