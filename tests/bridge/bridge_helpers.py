"""Helpers of the bridge tests: unique ROS domains and ports, bounded waits, sure process clean-up."""
from __future__ import annotations

import itertools
import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import zenoh

from piperack.bridge.session import open_session, session_config

REPO = Path(__file__).resolve().parents[2]
PYTHON = sys.executable
_domains = itertools.count()


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def ros_env() -> dict[str, str]:
    """A ROS domain in 40..60 of its own (other engineers' tests use other ranges); DDS on loopback only (the
    suite's environment, tests/conftest.py)."""
    domain = 40 + (os.getpid() * 7 + next(_domains)) % 21
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')


class Processes:
    """Started subprocesses, terminated (then killed) at teardown; output kept in files for failures."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.procs: list[tuple[subprocess.Popen[str], Path, Path]] = []

    def start(self, name: str, args: list[str], env: dict[str, str]) -> subprocess.Popen[str]:
        out, err = self.tmp / f'{name}.out', self.tmp / f'{name}.err'
        proc = subprocess.Popen(args, env=env, cwd=REPO, text=True, stdin=subprocess.DEVNULL,
                                stdout=out.open('w'), stderr=err.open('w'))
        self.procs.append((proc, out, err))
        return proc

    def output(self, proc: subprocess.Popen[str]) -> tuple[str, str]:
        for p, out, err in self.procs:
            if p is proc:
                return out.read_text(), err.read_text()
        raise KeyError(proc)

    def stop(self, proc: subprocess.Popen[str], kill: bool = False) -> None:
        if proc.poll() is None:
            proc.kill() if kill else proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)

    def close(self) -> None:
        for proc, _, _ in reversed(self.procs):
            self.stop(proc)


def start_router(processes: Processes, listen: str, name: str = 'router', connect: str = '', config: str = '',
                 env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    """`piperack zenoh-router` listening on ``listen`` (connected to ``connect``, zenoh's JSON5 ``config``
    relative to the repository), once it says it listens; AssertionError with its stderr if it exits."""
    args = [PYTHON, '-m', 'piperack.cli.main', 'zenoh-router', '--listen', listen]
    args += ['--connect', connect] if connect else []
    args += ['--config', config] if config else []
    proc = processes.start(name, args, env)
    wait_for(lambda: 'listening' in processes.output(proc)[0] or proc.poll() is not None, 20, f'{name} ready')
    assert proc.poll() is None, processes.output(proc)[1]
    return proc


def bridge_args(params_file: Path) -> list[str]:
    return [PYTHON, '-m', 'piperack.nodes.zenoh_bridge_node', '--ros-args', '--params-file', str(params_file)]


def write_bridge_params(path: Path, **bridge: object) -> Path:
    import yaml
    path.write_text(yaml.safe_dump({'zenoh_bridge_node': {'ros__parameters': {'bridge': bridge}}}))
    return path


def wait_for(predicate: Callable[[], bool], timeout: float, what: str, period: float = 0.02) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout} s waiting for {what}')
        time.sleep(period)


def client_session(endpoint: str, timeout: float = 20.0, config_file: str = '') -> zenoh.Session:
    """A client session to ``endpoint``, retried until the server listens (bounded)."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return open_session(session_config('client', (), (endpoint,), config_file=config_file,
                                              connect_timeout=1.0))
        except ValueError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)
