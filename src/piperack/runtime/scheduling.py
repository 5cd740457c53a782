"""Real-time scheduling of a node process (Linux): what a realtime run asks, what the kernel grants.

The control path of a realtime run (plant, MPC, arm controller) runs under SCHED_FIFO, the way
ros2_control's controller manager runs its loop (priority 50, memory locked): the Linux scheduler then
gives the CPU to a control-path thread the moment it wakes, whatever the observers (recorder, bridge,
live view, launcher) or any other process at normal priority are doing.  The observers stay at normal
scheduling, raised by a nice value above other normal processes (on their threads, and on their
session's autogroup where the kernel groups sessions: :func:`set_autogroup_nice`), so they catch up in
the slack of the control path and a CPU hog at normal priority cannot starve them (their samples wait
in the publishers' and readers' histories meanwhile).  docs/SYSTEM.md, "Real-time scheduling", has the
measurements behind each default.

:func:`apply_scheduling` sets the policy on every thread the process has (rclpy's and the middleware's
included); threads made later inherit it (so no SCHED_RESET_ON_FORK: the kernel applies it to every clone,
threads included, and a thread the middleware starts later would run at normal priority).
It also locks the process's memory (``mlockall``: no page fault in a period) and freezes the garbage
collector's generations (``gc.freeze``: the objects of start-up are never scanned again, so a
collection in a period costs microseconds).  Each measure is asked for separately and reported as
granted or refused with the kernel's reason: never an exception, the run goes on best-effort.

Safety: a control-path thread that spins at real-time priority must not freeze the machine.  The
kernel's RT throttling (``/proc/sys/kernel/sched_rt_runtime_us``, 950000 of 1000000 µs by default)
keeps 5 % of each CPU for normal tasks, but a host may have it off, so every real-time process also
gets RLIMIT_RTTIME: after ``rt_time_limit_s`` of CPU without a blocking system call the kernel sends
SIGXCPU, on which the process demotes itself to normal scheduling and says so (:func:`on_rt_overrun`);
at the hard limit (three times that) the kernel kills it.
"""
from __future__ import annotations

import ctypes
import errno
import gc
import os
import resource
import signal
from dataclasses import dataclass, field
from typing import Callable

from piperack.interface import RealtimeScheduling

POLICIES = {'fifo': os.SCHED_FIFO, 'rr': os.SCHED_RR}
_MCL_CURRENT, _MCL_FUTURE = 1, 2          # sys/mman.h
_CAP_IPC_LOCK, _CAP_SYS_NICE = 14, 23       # linux/capability.h
RT_RUNTIME = '/proc/sys/kernel/sched_rt_runtime_us'
RT_PERIOD = '/proc/sys/kernel/sched_rt_period_us'
AUTOGROUP = '/proc/self/autogroup'
HARD_LIMIT_FACTOR = 3
GRANT_HINT = ('grant it with "@realtime - rtprio 99" and "@realtime - memlock unlimited" in '
              '/etc/security/limits.conf (a member of group realtime, new login), or in a container '
              '--cap-add=sys_nice --ulimit rtprio=99 --ulimit memlock=-1 (docker/compose.yaml has them)')


@dataclass
class Grant:
    """What one process asked for and got: ``asked``/``granted`` as ``"fifo 50"``, ``"nice -10"`` or
    ``"other"``; ``refused`` holds the kernel's reason of each measure that was not granted."""

    asked: str
    granted: str
    memory_locked: bool = False
    gc_frozen: bool = False
    rt_time_limit_s: float | None = None
    refused: dict[str, str] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return not self.refused

    def fields(self) -> dict[str, str]:
        """Key-values for /diagnostics (strings, as DiagnosticStatus carries them)."""
        out = {'scheduling_asked': self.asked, 'scheduling_granted': self.granted,
               'memory_locked': str(self.memory_locked).lower(), 'gc_frozen': str(self.gc_frozen).lower()}
        if self.rt_time_limit_s is not None:
            out['rt_time_limit_s'] = f'{self.rt_time_limit_s:g}'
        if self.refused:
            out['scheduling_refused'] = '; '.join(f'{k}: {v}' for k, v in self.refused.items())
        return out


def role_request(params: RealtimeScheduling, node: str) -> tuple[str, int] | None:
    """What ``node`` asks for in a realtime run: (``'fifo'``/``'rr'``, priority) for the control path,
    (``'nice'``, value) for an observer, None when the run asks for normal scheduling (``other``)."""
    if params.policy == 'other':
        return None
    priority = params.priorities.of(node)
    if priority is not None:
        return params.policy, priority
    return 'nice', params.observer_nice


def threads(pid: int = 0) -> list[int]:
    """The thread ids of process ``pid`` (0: this one), from /proc."""
    return sorted(int(t) for t in os.listdir(f'/proc/{pid or os.getpid()}/task'))


def reason(exc: OSError) -> str:
    """The kernel's refusal ``exc`` in one phrase: its errno name, and for EPERM what is missing."""
    name = errno.errorcode.get(exc.errno or 0, str(exc.errno))
    if exc.errno == errno.EPERM:
        return f'{name}: {permission_text()}'
    return f'{name}: {exc.strerror}'


def permission_text() -> str:
    """Why a real-time request would be refused here, in the kernel's terms."""
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    return (f'no CAP_SYS_NICE (uid {os.geteuid()}), RLIMIT_RTPRIO {soft}' if not may_raise_priority()
            else 'refused by the kernel (a cgroup without real-time runtime?)')


def may_raise_priority() -> bool:
    """Whether this process holds CAP_SYS_NICE (root has it), the privilege behind real-time policies,
    negative nice values and RLIMIT_RTPRIO above the hard limit."""
    return _has_capability(_CAP_SYS_NICE)


def rt_permitted(priority: int) -> str | None:
    """None if this process may ask for real-time ``priority``, else the reason it may not (the
    kernel's rule: CAP_SYS_NICE, or RLIMIT_RTPRIO at least the priority)."""
    if may_raise_priority():
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    if soft != resource.RLIM_INFINITY and soft < priority:
        return f'no CAP_SYS_NICE (uid {os.geteuid()}) and RLIMIT_RTPRIO is {soft} (< {priority})'
    return None


def _has_capability(bit: int) -> bool:
    try:
        with open('/proc/self/status') as f:
            caps = next(line for line in f if line.startswith('CapEff:'))
    except (OSError, StopIteration):
        return os.geteuid() == 0
    return bool(int(caps.split()[1], 16) >> bit & 1)


def refusals_expected(params: RealtimeScheduling, priority: int) -> list[str]:
    """What the kernel will refuse a realtime run's processes here, by its rules, before they ask: the
    priority (CAP_SYS_NICE or RLIMIT_RTPRIO), locked memory (CAP_IPC_LOCK or an unlimited
    RLIMIT_MEMLOCK: a node locks some hundred MB) and the observers' negative nice (CAP_SYS_NICE or
    RLIMIT_NICE >= 20 - nice)."""
    out = []
    refused = rt_permitted(priority)
    if refused is not None:
        out.append(refused)
    memlock, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    if params.lock_memory and not _has_capability(_CAP_IPC_LOCK) and memlock != resource.RLIM_INFINITY:
        out.append(f'no CAP_IPC_LOCK and RLIMIT_MEMLOCK is {memlock // 1024} KiB: memory not locked')
    nice, _ = resource.getrlimit(resource.RLIMIT_NICE)
    if (params.observer_nice < 0 and not may_raise_priority() and nice != resource.RLIM_INFINITY
            and 20 - nice > params.observer_nice):
        out.append(f'RLIMIT_NICE is {nice} (nice {params.observer_nice} needs {20 - params.observer_nice}): the '
                   f'observers keep their nice value')
    return out


def rt_throttling() -> str | None:
    """None if the kernel's RT throttling leaves normal tasks some CPU, else a sentence saying it is
    off (sched_rt_runtime_us -1, or not less than the period)."""
    try:
        with open(RT_RUNTIME) as f:
            runtime = int(f.read())
        with open(RT_PERIOD) as f:
            period = int(f.read())
    except (OSError, ValueError):
        return None
    if runtime < 0 or runtime >= period:
        return (f'the kernel\'s RT throttling is off ({RT_RUNTIME} = {runtime} of {period}): a spinning '
                f'real-time node is stopped by its RLIMIT_RTTIME only')
    return None


def _set_policy(policy: int, priority: int, pid: int = 0) -> None:
    """Every thread of process ``pid`` under ``policy`` at ``priority``; OSError from the first refusal."""
    for tid in threads(pid):
        try:
            os.sched_setscheduler(tid, policy, os.sched_param(priority))
        except ProcessLookupError:   # a thread that ended meanwhile
            continue


def set_nice(value: int, pid: int = 0) -> None:
    """Nice ``value`` on every thread of process ``pid`` (Linux nice is per thread)."""
    for tid in threads(pid):
        try:
            os.setpriority(os.PRIO_PROCESS, tid, value)
        except ProcessLookupError:
            continue


def set_autogroup_nice(value: int) -> bool:
    """Nice ``value`` on this process's autogroup if it leads a session of its own (True), else nothing.

    With the kernel's autogroups (``/proc/sys/kernel/sched_autogroup_enabled``, on by default on
    desktop and many server kernels) every session is a scheduling group of its own, and the groups
    share the CPU fairly whatever their threads' nice values: a node's nice value then weighs only
    against its own session, and a CPU hog started from another terminal gets as much as the recorder.
    The launcher starts each node in a session of its own, whose group is the node alone.
    """
    if os.getsid(0) != os.getpid() or not os.path.exists(AUTOGROUP):
        return False
    with open(AUTOGROUP, 'w') as f:
        f.write(str(value))
    return True


def demote(pid: int = 0) -> None:
    """Every thread of process ``pid`` back to normal scheduling (always permitted)."""
    _set_policy(os.SCHED_OTHER, 0, pid)


def lock_memory() -> None:
    """mlockall(MCL_CURRENT | MCL_FUTURE): no page of this process is paged out, so no period waits on
    a page fault; OSError with the kernel's reason (RLIMIT_MEMLOCK too small for a non-root user)."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code))


def apply_scheduling(params: RealtimeScheduling, node: str,
                     on_overrun: Callable[[], None] | None = None) -> Grant | None:
    """Apply what ``node`` asks for in a realtime run (:func:`role_request`) to this process; None when
    scheduling is off.  ``on_overrun`` is called (in the main thread) after the process has been
    demoted on SIGXCPU (module text)."""
    request = role_request(params, node)
    if request is None:
        return None
    kind, value = request
    grant = Grant(asked=f'{kind} {value}', granted='other')
    if kind == 'nice':
        try:
            set_nice(value)
            grant.granted = f'nice {value}'
            if set_autogroup_nice(value):
                grant.granted += ' (autogroup too)'
        except OSError as exc:
            grant.refused['nice'] = reason(exc)
            grant.granted = f'nice {os.getpriority(os.PRIO_PROCESS, 0)}'
        return grant
    try:
        # The time limit first: a real-time thread is never without it.
        limit_us = int(params.rt_time_limit_s * 1e6)
        resource.setrlimit(resource.RLIMIT_RTTIME, (limit_us, HARD_LIMIT_FACTOR * limit_us))
        signal.signal(signal.SIGXCPU, lambda signum, frame: on_rt_overrun(on_overrun))
        grant.rt_time_limit_s = params.rt_time_limit_s
        _set_policy(POLICIES[kind], value)
        grant.granted = f'{kind} {value}'
    except (OSError, ValueError) as exc:
        grant.refused['policy'] = reason(exc) if isinstance(exc, OSError) else str(exc)
        demote()
    if params.lock_memory:
        try:
            lock_memory()
            grant.memory_locked = True
        except OSError as exc:
            grant.refused['memlock'] = reason(exc)
    if params.freeze_gc:
        gc.collect()
        gc.freeze()
        grant.gc_frozen = True
    return grant


def on_rt_overrun(then: Callable[[], None] | None) -> None:
    """SIGXCPU: a thread of this process ran its RLIMIT_RTTIME without blocking.  Demote every thread
    to normal scheduling (the process keeps running, the machine stays usable), then ``then``."""
    demote()
    if then is not None:
        then()
