"""Process supervision: every node its own OS process, its own log file, an isolated ROS domain.

Children run in their own session (a Ctrl-C in the terminal reaches the launcher only, which then
stops the nodes in reverse start order: SIGINT, then SIGTERM, then SIGKILL after a grace period).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from piperack import interface
from piperack.numerics import pin_numeric_kernels
from piperack.runtime.dds import local_dds_environment, names_a_profile, names_the_local_profile
from piperack.runtime.parent import LAUNCHER_PID_ENV, START_FD_ENV
from piperack.runtime.procfs import process_cpu_s

NODES_FILE = 'nodes.json'
# Stopped once every other node has exited: the recorder records what the others publish.
STOPPED_LAST = frozenset({interface.RECORDER})


def isolated_env(domain_id: int, run_dir: Path, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment of a run: its own ROS domain, DDS on this host only (the UDP-on-loopback profile and
    unicast discovery of piperack.runtime.dds.local_dds_environment, written into run_dir; a profile of
    the user's named in ``base`` is kept instead, with rmw's host-only discovery, LOCALHOST), logs under
    run_dir, unbuffered output so a dying node's last lines reach its log, single-threaded BLAS (the
    nodes' matrices are small, and OpenBLAS' worker threads spin while they wait: a third of the MPC
    node's CPU per control period before this, on a machine whose two cores the whole graph shares) and
    the numeric kernels of piperack.numerics (the same numbers on every machine of its level)."""
    env = dict(os.environ if base is None else base)
    if names_a_profile(env) and not names_the_local_profile(env):
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env.pop('ROS_STATIC_PEERS', None)
    else:
        env.update(local_dds_environment(run_dir))
    env.update({
        'ROS_DOMAIN_ID': str(domain_id),
        'ROS_LOG_DIR': str(run_dir / 'ros_log'),
        'PYTHONUNBUFFERED': '1',
        'RCUTILS_LOGGING_BUFFERED_STREAM': '0',
        'RCUTILS_COLORIZED_OUTPUT': '0',
        'OPENBLAS_NUM_THREADS': '1',
        'OMP_NUM_THREADS': '1',
    })
    env.pop('ROS_LOCALHOST_ONLY', None)
    pin_numeric_kernels(env)
    return env


def describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    return f'exit status {code}'


@dataclass
class NodeProcess:
    name: str
    popen: subprocess.Popen
    log_path: Path
    log: IO[bytes]

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def cpu_seconds(self) -> float | None:
        """CPU time [s] the process has used so far, user + system, all threads (Linux /proc); None
        once it has exited or where /proc is absent."""
        try:
            return process_cpu_s(self.popen.pid)
        except OSError:
            return None

    def tail(self, lines: int = 12) -> list[str]:
        self.log.flush()
        try:
            with self.log_path.open('r', errors='replace') as f:
                return [line.rstrip('\n') for line in deque(f, maxlen=lines)]
        except OSError:
            return []


class StartGate:
    """The launcher's end of the start pipe (piperack.runtime.parent): nodes started through it wait
    before joining the ROS domain until :meth:`open`; :meth:`close` unopened refuses them."""

    def __init__(self) -> None:
        self.read_fd, self._write_fd = os.pipe()
        self.waiting = 0
        self.opened = False

    def open(self) -> None:
        """Let every node started through the gate join the domain."""
        os.write(self._write_fd, b'1' * self.waiting)
        self.opened = True
        self.close()

    def close(self) -> None:
        """Refuse the nodes that still wait (if not opened); idempotent."""
        for fd in (self.read_fd, self._write_fd):
            if fd >= 0:
                os.close(fd)
        self.read_fd = self._write_fd = -1


class Supervisor:
    def __init__(self, run_dir: Path, env: dict[str, str], namespace: str = '') -> None:
        self.run_dir = run_dir
        self.env = env
        self.namespace = namespace   # '' or '/robot1' (piperack.interface.check_namespace)
        self.processes: list[NodeProcess] = []
        (run_dir / 'logs').mkdir(parents=True, exist_ok=True)

    def start(self, name: str, module: str, params_file: Path, gate: StartGate | None = None) -> NodeProcess:
        """Start node ``name`` (``python -m module``) on the scenario file; through ``gate`` it waits
        for :meth:`StartGate.open` before joining the ROS domain."""
        log_path = self.run_dir / 'logs' / f'{name}.log'
        log = log_path.open('wb')
        cmd = [sys.executable, '-m', module, '--ros-args', '-r', f'__node:={name}',
               '--params-file', str(params_file)]
        if self.namespace:
            # Every contract topic is relative; rclpy's TimeSource subscribes to the absolute /clock.
            cmd += ['-r', f'__ns:={self.namespace}', '-r', f'/clock:={self.namespace}/clock']
        env = {**self.env, LAUNCHER_PID_ENV: str(os.getpid())}
        if gate is not None:
            env[START_FD_ENV] = str(gate.read_fd)
            gate.waiting += 1
        popen = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                                 cwd=self.run_dir, start_new_session=True,
                                 pass_fds=(gate.read_fd,) if gate is not None else ())
        proc = NodeProcess(name, popen, log_path, log)
        self.processes.append(proc)
        return proc

    def wait_exited(self, timeout_s: float) -> bool:
        """Until every node has exited by itself (True) or ``timeout_s`` has passed (False)."""
        return _wait_exited(self.processes, timeout_s)

    def dead(self) -> list[NodeProcess]:
        """Processes that have exited (in start order)."""
        return [p for p in self.processes if p.returncode is not None]

    def stop_all(self, grace_s: float = 5.0) -> dict[str, int]:
        """Stop every node (reverse start order), the recorder after the others have exited: it takes
        what they sent last from its queues while they shut down (SIGINT ends its spinning at once);
        returns name -> exit code."""
        running = [p for p in reversed(self.processes) if p.returncode is None]
        self._stop([p for p in running if p.name not in STOPPED_LAST], grace_s)
        self._stop([p for p in running if p.name in STOPPED_LAST], grace_s)
        for p in self.processes:
            p.log.close()
        return {p.name: p.popen.wait() for p in self.processes}

    @staticmethod
    def _stop(running: list[NodeProcess], grace_s: float) -> None:
        """SIGINT, then SIGTERM after ``grace_s``, then SIGKILL (5 s more), until every one has exited."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if not running:
                return
            for p in running:
                if p.returncode is None:
                    try:
                        p.popen.send_signal(sig)
                    except ProcessLookupError:
                        pass
            _wait_exited(running, grace_s if sig != signal.SIGKILL else 5.0)
            running = [p for p in running if p.returncode is None]


def _wait_exited(processes: list[NodeProcess], timeout_s: float) -> bool:
    """Until every one of ``processes`` has exited (True) or ``timeout_s`` has passed (False)."""
    deadline = time.monotonic() + timeout_s
    while any(p.returncode is None for p in processes):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def write_nodes(supervisor: Supervisor, run_dir: Path, restarts: list[dict[str, Any]] = ()) -> None:
    """RUN_DIR/nodes.json: pid and log of every node process now running, and its restarts so far."""
    (run_dir / NODES_FILE).write_text(json.dumps(
        {p.name: {'pid': p.popen.pid, 'log': str(p.log_path), 'restarts': sum(e['node'] == p.name for e in restarts)}
         for p in supervisor.processes}, indent=2))
