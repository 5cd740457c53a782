"""Helpers of the system tests: `piperack run` as a real subprocess, each run in its own ROS domain.

ROS_DOMAIN_ID values 1..29 belong to these tests, with DDS on loopback only (the launcher's and the
suite's environment, piperack.runtime.dds.local_dds_environment).  Every test that starts ROS names its
own slot 1..29, used by no other test (slots 6..9: the viewer's tests); :func:`domain` rotates the
slots by the session's number (:func:`session_number`: the same in every xdist worker of a session),
so the tests of one session
never share a domain, even on two workers, and two sessions on one machine are unlikely to (the
launcher also refuses a domain where another run's plant is already publishing /clock).
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
import zlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from piperack import resources
from piperack.launch.run import SERIES_FILE, load_series
from piperack.launch.supervisor import NODES_FILE

ROOT = Path(__file__).resolve().parents[2]


def scenario(name: str) -> Path:
    return resources.config_path(name)


@dataclass
class Run:
    returncode: int
    stdout: str
    stderr: str
    run_dir: Path

    @property
    def summary(self) -> dict:
        return json.loads((self.run_dir / 'summary.json').read_text())

    @property
    def series(self) -> dict[str, dict[str, np.ndarray]]:
        return load_series(self.run_dir / SERIES_FILE)

    @property
    def nodes(self) -> dict:
        return json.loads((self.run_dir / NODES_FILE).read_text())


def session_number() -> int:
    """A number shared by every process of this pytest session: the xdist workers of a parallel run
    read their run's id (PYTEST_XDIST_TESTRUNUID, the same in every worker), a plain session uses its
    process id."""
    run_id = os.environ.get('PYTEST_XDIST_TESTRUNUID')
    return zlib.crc32(run_id.encode()) if run_id else os.getpid()


def domain(slot: int) -> int:
    """The ROS domain of test slot 1..29 in this session."""
    return 1 + (slot - 1 + session_number()) % 29


def command(scenario_path: Path, run_dir: Path, slot: int, *args: str) -> list[str]:
    return [sys.executable, '-m', 'piperack.cli.main', 'run', str(scenario_path), '--run-dir', str(run_dir),
            '--domain-id', str(domain(slot)), *args]


def piperack_run(scenario_path: Path, run_dir: Path, slot: int, *args: str, timeout: float = 400.0) -> Run:
    proc = subprocess.run(command(scenario_path, run_dir, slot, *args), capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)
    return Run(proc.returncode, proc.stdout, proc.stderr, run_dir)


def piperack_runs(runs: list[tuple], timeout: float = 400.0) -> list[Run]:
    """Several `piperack run`s at once, each ``(scenario, run dir, slot, *arguments)`` in the domain of its
    own slot: a lockstep run's steps pass one at a time along its chain of processes, which leaves a
    core idle much of the time, so the runs of one test go together."""
    with ThreadPoolExecutor(len(runs)) as pool:
        return list(pool.map(lambda r: piperack_run(*r, timeout=timeout), runs))


# summary.json entries measured on the wall clock or the CPU, or naming the run's directory: they differ
# between any two runs.  Every other entry of a lockstep run is a function of the scenario alone.
WALL_CLOCK_ENTRIES = frozenset({'wall_time_s', 'run_dir', 'real_time_factor', 'cpu_ms_per_step', 'command_wait_ms',
                                'plant_step_ms', 'mpc_solve_ms', 'controller_step_ms', 'realtime_verdict',
                                'schedule_slip_s'})
EXPECTED_SUMMARIES = Path(__file__).with_name('expected_summaries.json')
UPDATE_OPTION = '--update-expected-summaries'


def behaviour(summary: dict) -> dict:
    """The entries of a lockstep run's summary.json that its scenario determines, as JSON stores them."""
    return json.loads(json.dumps({k: v for k, v in summary.items() if k not in WALL_CLOCK_ENTRIES}))


def summary_differences(config, name: str, summary: dict) -> dict[str, tuple]:
    """``{entry: (committed, this run)}`` for every entry of ``summary`` that differs from the value
    committed under ``name`` in expected_summaries.json (NaN equals NaN: compared as JSON text).  The
    committed values hold on every x86-64-v3 machine: the kernels are pinned (piperack.numerics).

    With ``pytest --update-expected-summaries`` the run's values are written there first (the other
    names in the file are kept), for a deliberate change of behaviour: review the diff and commit it."""
    actual = behaviour(summary)
    if config.getoption(UPDATE_OPTION):
        import fcntl
        import tempfile
        with open(Path(tempfile.gettempdir()) / 'piperack-expected-summaries.lock', 'w') as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # the workers of a parallel session write one file
            stored = json.loads(EXPECTED_SUMMARIES.read_text()) if EXPECTED_SUMMARIES.exists() else {}
            stored[name] = actual
            EXPECTED_SUMMARIES.write_text(json.dumps(stored, indent=1, sort_keys=True) + '\n')
    expected = json.loads(EXPECTED_SUMMARIES.read_text()).get(name, {})

    def text(value) -> str:
        return json.dumps(value, sort_keys=True)
    return {k: (expected.get(k), actual.get(k)) for k in sorted(expected.keys() | actual.keys())
            if text(expected.get(k)) != text(actual.get(k))}


def served_port(log: Path, proc: subprocess.Popen) -> int:
    """The port a foxglove_node chose (port 0: any free one), from its log ``log``."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        found = re.search(r'ws://127\.0\.0\.1:(\d+)', log.read_text()) if log.exists() else None
        if found:
            return int(found.group(1))
        time.sleep(0.05)
    raise AssertionError(f'no Foxglove server in {log}: {log.read_text() if log.exists() else ""}')


class ServiceCaller:
    """A node of the test in a run's ROS domain, spinning in a thread of its own, that calls other nodes'
    services (their parameter services, as ``ros2 param`` would)."""

    TIMEOUT_S = 30.0   # a piperack node serves requests at least every 0.5 s of wall time

    def __init__(self, domain_id: int, name: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.clients: dict[str, object] = {}
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:   # the context is shut down under it at the end
            pass

    def call(self, srv, service: str, request):
        """The response of ``service`` (type ``srv``) to ``request``; fails if it is not offered or silent.

        The client is made at the first call, once the service exists: made before its server (ahead
        of the run), its calls went unanswered in every try."""
        client = self.clients.get(service)
        if client is None:
            client = self.clients[service] = self.node.create_client(srv, service)
        assert client.wait_for_service(timeout_sec=self.TIMEOUT_S), f'{service} not offered'
        response = client.call(request, timeout_sec=self.TIMEOUT_S)
        assert response is not None, f'{service} did not answer'
        return response

    def close(self) -> None:
        import rclpy
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

