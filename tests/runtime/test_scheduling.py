"""Real-time scheduling of a node process (piperack.runtime.scheduling), checked in real child processes.

Each child applies a request the way a node does and reports what the kernel shows afterwards (the policy
and nice value of every thread from /proc, locked memory, the garbage collector's frozen objects,
RLIMIT_RTTIME).  The refusals are produced the way a user meets them: a process without CAP_SYS_NICE
(``setpriv``) and with RLIMIT_RTPRIO 0.
"""
from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys

import pytest
from scheduling_helpers import no_rtprio, unprivileged, wait_until

from piperack.interface import RealtimeScheduling
from piperack.runtime import scheduling

PRIVILEGED = scheduling.may_raise_priority()
needs_privilege = pytest.mark.skipif(not PRIVILEGED, reason='real-time policies need CAP_SYS_NICE here')

CHILD = r'''
import gc, json, os, resource, signal, sys, threading, time
from piperack.core.config import build
from piperack.interface import RealtimeScheduling
from piperack.runtime import scheduling
before = threading.Thread(target=time.sleep, args=(30,), daemon=True)
before.start()                                # a thread the process had before (rclpy's, the middleware's)
params = build(RealtimeScheduling, json.loads(sys.argv[1]))
grant = scheduling.apply_scheduling(params, sys.argv[2], lambda: print('DEMOTED', flush=True))
after = threading.Thread(target=time.sleep, args=(30,), daemon=True)
after.start()                                 # one made later inherits it
def locked_kb():
    with open('/proc/self/status') as f:
        return int(next(l for l in f if l.startswith('VmLck:')).split()[1])
print(json.dumps({
    'grant': None if grant is None else grant.fields(),
    'policies': sorted({os.sched_getscheduler(t) for t in scheduling.threads()}),
    'priorities': sorted({os.sched_getparam(t).sched_priority for t in scheduling.threads()}),
    'nices': sorted({os.getpriority(os.PRIO_PROCESS, t) for t in scheduling.threads()}),
    'threads': len(scheduling.threads()),
    'locked_kb': locked_kb(), 'frozen': gc.get_freeze_count(),
    'rttime': resource.getrlimit(resource.RLIMIT_RTTIME),
    'autogroup': open('/proc/self/autogroup').read().strip() if os.path.exists('/proc/self/autogroup') else None}),
    flush=True)
if len(sys.argv) > 3:                         # then spin: a control loop that never blocks
    if sys.argv[3] == 'ignore-sigxcpu':
        signal.signal(signal.SIGXCPU, signal.SIG_IGN)
    while True:
        pass
'''


def child(params: dict, node: str, *extra: str, prefix: list[str] = (), preexec=None,
          session: bool = False) -> subprocess.Popen:
    return subprocess.Popen([*prefix, sys.executable, '-c', CHILD, json.dumps(params), node, *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=preexec,
                            start_new_session=session)


def report(params: dict, node: str, **kw) -> dict:
    proc = child(params, node, **kw)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    return json.loads(out.splitlines()[-1])


def test_each_role_asks_for_its_own_policy():
    params = RealtimeScheduling()
    assert [scheduling.role_request(params, n) for n in ('plant_node', 'mpc_node', 'arm_controller_node')] \
        == [('fifo', 50)] * 3
    assert scheduling.role_request(params, 'recorder_node') == ('nice', -10)
    assert scheduling.role_request(params, 'zenoh_bridge_node') == ('nice', -10)
    assert scheduling.role_request(RealtimeScheduling(policy='other'), 'plant_node') is None
    assert scheduling.role_request(RealtimeScheduling(policy='rr'), 'mpc_node') == ('rr', 50)


@needs_privilege
def test_the_control_path_gets_fifo_on_every_thread_memory_locked_gc_frozen():
    r = report({'priorities': {'plant_node': 61}}, 'plant_node')
    assert r['grant']['scheduling_granted'] == 'fifo 61' and 'scheduling_refused' not in r['grant']
    assert r['threads'] >= 3 and r['policies'] == [os.SCHED_FIFO] and r['priorities'] == [61]
    assert r['locked_kb'] > 10_000 and r['grant']['memory_locked'] == 'true'
    assert r['frozen'] > 1000 and r['grant']['gc_frozen'] == 'true'
    assert r['rttime'] == [1_000_000, 3_000_000]


@needs_privilege
def test_an_observer_gets_its_nice_value_and_no_real_time_policy():
    r = report({'observer_nice': -7}, 'recorder_node')
    assert r['grant']['scheduling_granted'] == 'nice -7'   # not a session leader: its session's group untouched
    assert r['policies'] == [os.SCHED_OTHER] and r['nices'] == [-7] and r['frozen'] == 0


@needs_privilege
@pytest.mark.skipif(not os.path.exists(scheduling.AUTOGROUP), reason='no autogroups in this kernel')
def test_an_observer_leading_its_own_session_sets_its_autogroups_nice_too():
    """As the launcher starts every node: in a session of its own, whose autogroup is the node alone."""
    r = report({'observer_nice': -7}, 'zenoh_bridge_node', session=True)
    assert r['grant']['scheduling_granted'] == 'nice -7 (autogroup too)'
    assert r['autogroup'].endswith('nice -7') and r['nices'] == [-7]


def test_without_the_privilege_every_measure_is_refused_with_the_reason_and_the_process_goes_on():
    proc = child({}, 'arm_controller_node', prefix=unprivileged(), preexec=no_rtprio)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    r = json.loads(out.splitlines()[-1])
    refused = r['grant']['scheduling_refused']
    assert r['grant']['scheduling_asked'] == 'fifo 50' and r['grant']['scheduling_granted'] == 'other'
    assert 'policy: EPERM: no CAP_SYS_NICE' in refused and 'RLIMIT_RTPRIO 0' in refused
    assert 'memlock: ' in refused and r['locked_kb'] == 0
    assert r['policies'] == [os.SCHED_OTHER]
    observer = child({}, 'recorder_node', prefix=unprivileged(), preexec=no_rtprio)
    out, err = observer.communicate(timeout=60)
    assert 'nice: EACCES' in json.loads(out.splitlines()[-1])['grant']['scheduling_refused'], err
    assert 'rtprio 99' in scheduling.GRANT_HINT and '--cap-add=sys_nice' in scheduling.GRANT_HINT


def test_rt_priority_is_permitted_with_rtprio_alone(monkeypatch):
    """The kernel's rule: CAP_SYS_NICE, or a priority within RLIMIT_RTPRIO (limits.conf's ``rtprio``)."""
    monkeypatch.setattr(scheduling, 'may_raise_priority', lambda: False)
    for soft, permitted in ((0, False), (49, False), (50, True), (99, True), (resource.RLIM_INFINITY, True)):
        monkeypatch.setattr(scheduling.resource, 'getrlimit', lambda which, soft=soft: (soft, soft))
        refusal = scheduling.rt_permitted(50)
        assert (refusal is None) == permitted, soft
        assert permitted or f'RLIMIT_RTPRIO is {soft} (< 50)' in refusal


@needs_privilege
def test_a_spinning_real_time_process_is_demoted_at_its_rt_time_limit():
    """SIGXCPU at RLIMIT_RTTIME: the process drops to normal scheduling by itself and says so."""
    proc = child({'rt_time_limit_s': 0.1, 'lock_memory': False}, 'mpc_node', 'spin')
    try:
        first = json.loads(proc.stdout.readline())
        assert first['policies'] == [os.SCHED_FIFO]
        assert proc.stdout.readline().strip() == 'DEMOTED'
        assert wait_until(lambda: {os.sched_getscheduler(t) for t in scheduling.threads(proc.pid)}
                        == {os.SCHED_OTHER}, 5.0)
        assert proc.poll() is None            # it spins on, harmless at normal priority
    finally:
        proc.kill()
        proc.wait()


@needs_privilege
def test_a_spinning_real_time_process_that_cannot_demote_itself_is_killed_at_the_hard_limit():
    """A spin the process's own handler cannot stop (SIGXCPU ignored here): the kernel's SIGKILL at
    three times the limit."""
    proc = child({'rt_time_limit_s': 0.1, 'lock_memory': False}, 'plant_node', 'ignore-sigxcpu')
    try:
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        proc.kill()
        proc.wait()


def test_rt_throttling_off_is_recognised(tmp_path, monkeypatch):
    runtime, period = tmp_path / 'runtime', tmp_path / 'period'
    period.write_text('1000000\n')
    monkeypatch.setattr(scheduling, 'RT_RUNTIME', str(runtime))
    monkeypatch.setattr(scheduling, 'RT_PERIOD', str(period))
    for value, off in (('950000', False), ('-1', True), ('1000000', True)):
        runtime.write_text(value + '\n')
        assert (scheduling.rt_throttling() is not None) == off, value
    assert 'RLIMIT_RTTIME' in scheduling.rt_throttling()


@needs_privilege
def test_the_plants_brief_block_in_a_late_period_keeps_it_within_its_rt_time_limit():
    """A plant behind its realtime schedule blocks LATE_BLOCK_S once per period (plant_node._pace): it is
    never taken for a spinning process, however long it stays behind."""
    code = r'''
import os, resource, signal, sys, time
from piperack.nodes.plant_node import LATE_BLOCK_S
signals = []
signal.signal(signal.SIGXCPU, lambda *_: signals.append(1))
resource.setrlimit(resource.RLIMIT_RTTIME, (100_000, 300_000))
os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
start = time.monotonic()
while time.monotonic() - start < 0.6:      # 5 ms of work per period, never on time
    t = time.monotonic()
    while time.monotonic() - t < 0.005:
        pass
    time.sleep(LATE_BLOCK_S)
# The claim is the loop's: the interpreter's exit (handlers reset, modules torn down) can run unblocked
# for longer than this 0.1 s limit on a slow host, and SIGXCPU's default action would kill it.
os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
print(len(signals))
'''
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == '0', proc.stderr


def test_the_refusals_a_run_will_meet_are_predicted_by_the_kernels_rules(monkeypatch):
    limits = {resource.RLIMIT_RTPRIO: 0, resource.RLIMIT_MEMLOCK: 64 * 1024, resource.RLIMIT_NICE: 0}
    monkeypatch.setattr(scheduling, '_has_capability', lambda bit: False)
    monkeypatch.setattr(scheduling.resource, 'getrlimit', lambda which: (limits[which], limits[which]))
    said = scheduling.refusals_expected(RealtimeScheduling(), 50)
    assert [s.split()[0] for s in said] == ['no', 'no', 'RLIMIT_NICE']
    assert 'RLIMIT_RTPRIO is 0' in said[0] and 'RLIMIT_MEMLOCK is 64 KiB' in said[1]
    assert 'RLIMIT_NICE is 0 (nice -10 needs 30)' in said[2]
    limits.update({resource.RLIMIT_RTPRIO: 99, resource.RLIMIT_MEMLOCK: resource.RLIM_INFINITY,
                   resource.RLIMIT_NICE: 30})    # limits.conf's rtprio 99, memlock unlimited, nice -10
    assert scheduling.refusals_expected(RealtimeScheduling(), 50) == []
    monkeypatch.setattr(scheduling, '_has_capability', lambda bit: True)
    limits.update({resource.RLIMIT_RTPRIO: 0, resource.RLIMIT_MEMLOCK: 64 * 1024, resource.RLIMIT_NICE: 0})
    assert scheduling.refusals_expected(RealtimeScheduling(), 50) == []   # root: CAP_SYS_NICE, CAP_IPC_LOCK
