"""A node waits for its launcher's start and ends with its launcher (piperack.runtime.parent): a grandchild
asks for the parent-death signal and its parent is SIGKILLed; children wait on the launcher's start gate."""
from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import textwrap

import pytest

from piperack.launch.supervisor import StartGate
from piperack.runtime.parent import LAUNCHER_PID_ENV, START_FD_ENV, end_with_launcher, wait_for_start

# The "node": asks for the signal, reports it is armed, then waits; SIGTERM is its clean stop.
NODE = textwrap.dedent('''
    import os, signal, sys, time
    from piperack.runtime.parent import end_with_launcher
    def stop(signum, frame):
        print('stopped by', signal.Signals(signum).name, flush=True)
        sys.exit(0)
    signal.signal(signal.SIGTERM, stop)
    print('armed' if end_with_launcher() else 'not armed', os.getpid(), flush=True)
    time.sleep(120)
    print('not stopped', flush=True)
''')
# The "launcher": starts the node with its own pid in the environment (or `launcher_pid`), reports its exit.
LAUNCHER = textwrap.dedent('''
    import os, subprocess, sys, time
    env = dict(os.environ)
    env[{key!r}] = {pid} or str(os.getpid())
    node = subprocess.Popen([sys.executable, '-c', {node!r}], env=env)
    print('node exited with', node.wait(), flush=True)
    time.sleep(120)
''')


def _launch(launcher_pid: str = "''") -> tuple[subprocess.Popen, list[str]]:
    code = LAUNCHER.format(key=LAUNCHER_PID_ENV, pid=launcher_pid, node=NODE)
    launcher = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True)
    return launcher, launcher.stdout.readline().split()


def _rest_of_output(launcher: subprocess.Popen) -> str:
    """What the node printed until it exited (it holds the pipe's write end: EOF is its exit)."""
    try:
        return launcher.stdout.read()
    finally:
        launcher.stdout.close()


def test_a_node_is_stopped_when_its_launcher_is_killed():
    launcher, (state, _pid) = _launch()
    assert state == 'armed'
    launcher.kill()
    launcher.wait()
    assert _rest_of_output(launcher) == 'stopped by SIGTERM\n'


def test_a_node_whose_launcher_is_already_gone_stops_at_once():
    launcher, first = _launch(launcher_pid=repr(str(2 ** 22 + 1)))   # not its parent: above pid_max
    try:
        assert first == ['stopped', 'by', 'SIGTERM']
        assert launcher.stdout.readline() == 'node exited with 0\n'   # while its launcher still ran
    finally:
        launcher.kill()
        launcher.wait()
        launcher.stdout.close()


def test_a_process_not_started_by_a_launcher_is_not_armed():
    assert end_with_launcher({}) is False
    signum = ctypes.c_int(-1)
    assert ctypes.CDLL(None).prctl(2, ctypes.byref(signum), 0, 0, 0) == 0   # PR_GET_PDEATHSIG
    assert signum.value == 0


# The start pipe: a node blocks before joining the domain until the launcher's gate opens or closes.
WAITER = textwrap.dedent('''
    from piperack.runtime.parent import wait_for_start
    print('waiting', flush=True)
    print('started' if wait_for_start() else 'refused', flush=True)
''')


def _waiters(gate: StartGate, n: int) -> list[subprocess.Popen]:
    out = []
    for _ in range(n):
        env = dict(os.environ, **{START_FD_ENV: str(gate.read_fd)})
        gate.waiting += 1
        out.append(subprocess.Popen([sys.executable, '-c', WAITER], env=env, pass_fds=(gate.read_fd,),
                                    stdout=subprocess.PIPE, text=True))
        assert out[-1].stdout.readline() == 'waiting\n'
    return out


@pytest.mark.parametrize('opened', [True, False])
def test_nodes_wait_at_the_gate_until_it_opens_or_closes(opened):
    gate = StartGate()
    waiters = _waiters(gate, 3)
    try:
        assert all(w.poll() is None for w in waiters)   # blocked: nothing written, the pipe still open
        gate.open() if opened else gate.close()
        assert [w.communicate(timeout=60)[0] for w in waiters] == [('started\n' if opened else 'refused\n')] * 3
    finally:
        gate.close()
        for w in waiters:
            w.kill()
            w.wait()


def test_without_a_gate_a_node_starts_at_once():
    assert wait_for_start({}) is True


# A teardown that hangs: in the node's own code, or in a finaliser after its main has returned.
HANGING_TEARDOWN = textwrap.dedent('''
    import atexit, sys, time
    from piperack.runtime.parent import leave_within
    def teardown():
        time.sleep(120)
    if sys.argv[1] == 'finaliser':
        atexit.register(teardown)
        leave_within(0.5)
    else:
        leave_within(0.5)
        teardown()
''')


@pytest.mark.parametrize('where', ['teardown', 'finaliser'])
def test_a_teardown_that_hangs_past_the_deadline_exits_with_its_stacks(where):
    proc = subprocess.run([sys.executable, '-c', HANGING_TEARDOWN, where], capture_output=True, text=True,
                          timeout=60)   # a hang guard: the deadline is 0.5 s
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.startswith('Timeout (0:00:00.500000)!\n'), proc.stderr
    assert 'in teardown' in proc.stderr   # the frame that hung, for the log reader


def test_a_teardown_within_the_deadline_keeps_its_exit_status():
    code = 'from piperack.runtime.parent import leave_within\nleave_within(30.0)\nraise SystemExit(3)'
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert (proc.returncode, proc.stderr) == (3, '')
