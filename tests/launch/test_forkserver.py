"""The run's fork server (piperack.launch.forkserver): its children are started as ``python -m`` would
start them, it reports their exits as subprocess does, and it ends with its launcher."""
from __future__ import annotations

import json
import os
import signal
import textwrap
import time
from pathlib import Path

import pytest

from piperack.launch.forkserver import FORK_ENV, ForkServer, ForkServerLost
from piperack.launch.supervisor import StartGate

# A node stand-in: what it was started with, as JSON on stdout, and exit status 3.  IMPORTED_IN tells
# whether the server imported it (a forked child) or the child itself (an executed one).
PROBE = '''
import json, os, sys
from piperack.runtime.parent import LAUNCHER_PID_ENV, wait_for_start

IMPORTED_IN = os.getpid()


def main():
    started = wait_for_start()
    with open(f'/proc/{os.getpid()}/comm') as f:
        comm = f.read().strip()
    print(json.dumps({'argv': sys.argv[1:], 'cwd': os.getcwd(), 'marker': os.environ.get('PROBE_MARKER'),
                      'started': started, 'own_session': os.getsid(0) == os.getpid(),
                      'stdin_is_devnull': os.path.samestat(os.fstat(0), os.stat(os.devnull)),
                      'parent_named': os.environ[LAUNCHER_PID_ENV] == str(os.getppid()),
                      'imported_by_server': IMPORTED_IN != os.getpid(), 'comm': comm}))
    return 3


if __name__ == '__main__':   # executed (python -m) rather than forked
    sys.exit(main())
'''
SLEEPER = '''
import time


def main():
    time.sleep(60)
    return 0
'''
BROKEN = '''
raise ImportError('probe_broken needs a library this machine does not have')
'''
THREADED = '''
import threading, time
threading.Thread(target=time.sleep, args=(60,), daemon=True).start()
''' + PROBE


@pytest.fixture
def modules(tmp_path: Path) -> dict[str, str]:
    """The stand-in modules written to tmp_path/mods, and the environment that finds them."""
    mods = tmp_path / 'mods'
    mods.mkdir()
    for name, text in {'probe': PROBE, 'probe_sleeper': SLEEPER, 'probe_broken': BROKEN,
                       'probe_threaded': THREADED}.items():
        (mods / f'{name}.py').write_text(textwrap.dedent(text))
    path = os.environ.get('PYTHONPATH')
    return {**os.environ, 'PYTHONPATH': str(mods) + (os.pathsep + path if path else ''), 'PROBE_MARKER': 'm1'}


def _server(tmp_path: Path, env: dict[str, str], *modules: str) -> ForkServer:
    return ForkServer(modules, env, tmp_path, tmp_path / 'forkserver.log')


def _spawn(server: ForkServer, tmp_path: Path, env: dict[str, str], module: str, gate: StartGate | None = None):
    log_path = tmp_path / f'{module}.{time.monotonic_ns()}.log'
    with log_path.open('wb') as log:
        child = server.spawn(module, module, ['--ros-args', '-r', f'__node:={module}'], env, tmp_path,
                             log.fileno(), gate.read_fd if gate is not None else None)
    if gate is not None:
        gate.waiting += 1
    return child, log_path


def _wait(child, timeout_s: float = 30.0) -> int:
    return child.wait(timeout_s)


def test_a_child_is_started_as_python_m_would_start_it(tmp_path, modules):
    server = _server(tmp_path, modules, 'probe')
    try:
        gate = StartGate()
        child, log_path = _spawn(server, tmp_path, modules, 'probe', gate)
        gate.open()
        assert _wait(child) == 3
        seen = json.loads(log_path.read_text().splitlines()[-1])
        assert seen == {'argv': ['--ros-args', '-r', '__node:=probe'], 'cwd': str(tmp_path), 'marker': 'm1',
                        'started': True, 'own_session': True, 'stdin_is_devnull': True, 'parent_named': True,
                        'imported_by_server': True, 'comm': 'probe'}
        assert child.forked
    finally:
        assert server.close() == 0


def test_a_closed_gate_reaches_the_child_and_a_signal_is_reported_like_subprocess(tmp_path, modules):
    server = _server(tmp_path, modules, 'probe', 'probe_sleeper')
    try:
        gate = StartGate()
        refused, log_path = _spawn(server, tmp_path, modules, 'probe', gate)
        gate.close()
        assert _wait(refused) == 3
        assert json.loads(log_path.read_text().splitlines()[-1])['started'] is False
        sleeper, _ = _spawn(server, tmp_path, modules, 'probe_sleeper')
        assert sleeper.poll() is None
        sleeper.send_signal(signal.SIGKILL)
        assert _wait(sleeper) == -signal.SIGKILL
        sleeper.send_signal(signal.SIGTERM)   # exited: not sent (the pid may be another process's by now)
    finally:
        server.close()


def test_a_module_that_fails_to_import_fails_in_its_own_log(tmp_path, modules):
    server = _server(tmp_path, modules, 'probe_broken')
    try:
        child, log_path = _spawn(server, tmp_path, modules, 'probe_broken')
        assert _wait(child) == 1
        log = log_path.read_text()
        assert 'Traceback' in log and "ImportError: probe_broken needs a library" in log
        assert 'importing probe_broken failed' in (tmp_path / 'forkserver.log').read_text()
    finally:
        server.close()


def test_imports_that_start_a_thread_make_every_child_executed_instead(tmp_path, modules):
    server = _server(tmp_path, modules, 'probe_threaded')
    try:
        child, log_path = _spawn(server, tmp_path, modules, 'probe_threaded')
        assert _wait(child) == 3
        seen = json.loads(log_path.read_text().splitlines()[-1])
        assert not child.forked and seen['imported_by_server'] is False
        assert seen['argv'] == ['--ros-args', '-r', '__node:=probe_threaded'] and seen['cwd'] == str(tmp_path)
        assert 'the imports started threads' in (tmp_path / 'forkserver.log').read_text()
    finally:
        server.close()


def test_a_lost_server_stops_its_children_and_refuses_new_ones(tmp_path, modules):
    server = _server(tmp_path, modules, 'probe_sleeper')
    child, _ = _spawn(server, tmp_path, modules, 'probe_sleeper')
    try:
        assert child.pid > 0   # answered: the child exists before the server goes
        server.process.kill()
        assert _wait(child) == -signal.SIGTERM   # the end-with-parent signal; its status went with the server
        with pytest.raises(ForkServerLost, match='fork server'):
            _spawn(server, tmp_path, modules, 'probe_sleeper')
    finally:
        if child.poll() is None:
            os.kill(child.pid, signal.SIGKILL)
        server.close()


def test_answers_come_in_request_order_whichever_pid_is_asked_first(tmp_path, modules):
    server = _server(tmp_path, modules, 'probe')
    try:
        children = [_spawn(server, tmp_path, modules, 'probe') for _ in range(3)]
        pids = [children[2][0].pid, children[0][0].pid, children[1][0].pid]
        assert len(set(pids)) == 3
        for child, log_path in children:
            assert _wait(child) == 3
            assert json.loads(log_path.read_text().splitlines()[-1])['imported_by_server'] is True
    finally:
        server.close()


def test_fork_nodes_0_executes_every_node_and_imports_nothing(tmp_path, modules):
    server = _server(tmp_path, {**modules, FORK_ENV: '0'}, 'probe')
    try:
        child, log_path = _spawn(server, tmp_path, modules, 'probe')
        assert _wait(child) == 3
        assert not child.forked
        assert json.loads(log_path.read_text().splitlines()[-1])['imported_by_server'] is False
        assert f'{FORK_ENV}=0' in (tmp_path / 'forkserver.log').read_text()
    finally:
        server.close()
