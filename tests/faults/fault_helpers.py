"""Helpers of the fault-injection suite: runs of `piperack run` in the suite's ROS domains, a fault
injected while a run is going, and the measurements the RELIABILITY table reports.

Runs reuse tests/system/system_helpers (Run, scenario, ROOT); only the domain differs: this suite owns
ROS_DOMAIN_ID 30..39 (the system tests 1..29, the bridge tests 40..60, the bag tests 61..90) and
rotates its slots by the session's number like the system tests do (system_helpers.session_number).
The whole suite runs on one worker of a parallel session (tests/conftest.py), so its slots need be
distinct only among the runs that overlap within it (run_together).  Other sessions on the
machine may hold a domain (the bridge tests draw theirs from 30..60): when the launcher refuses a
domain in use, the run is retried on the next slots (ATTEMPTS).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from system_helpers import ROOT, Run, session_number

FIRST_DOMAIN, DOMAINS = 30, 10
ATTEMPTS = 3
CONTROL_PERIOD_S = 0.01
IN_USE = 'is in use by another run'


def domain(slot: int, attempt: int = 0) -> int:
    """The ROS domain of fault slot 0..9 in this session (30..39), at the given retry."""
    return FIRST_DOMAIN + (slot + 3 * attempt + session_number()) % DOMAINS


def command(scenario_path: Path, run_dir: Path, domain_id: int, *args: str) -> list[str]:
    return [sys.executable, '-m', 'piperack.cli.main', 'run', str(scenario_path), '--run-dir', str(run_dir),
            '--domain-id', str(domain_id), *args]


def run(scenario_path: Path, run_dir: Path, slot: int, *args: str, timeout: float = 200.0) -> Run:
    for attempt in range(ATTEMPTS):
        proc = subprocess.run(command(scenario_path, run_dir, domain(slot, attempt), *args), capture_output=True,
                              text=True, timeout=timeout, cwd=ROOT)
        if IN_USE not in proc.stderr:
            break
    return Run(proc.returncode, proc.stdout, proc.stderr, run_dir)


@dataclass
class LiveRun:
    """A `piperack run` in progress, its plain progress lines read as they come."""

    proc: subprocess.Popen
    run_dir: Path
    domain: int
    seen: list[str]

    @classmethod
    def start(cls, scenario_path: Path, run_dir: Path, slot: int, *args: str) -> 'LiveRun':
        """Started once the launcher has taken its domain (its "run dir" line)."""
        for attempt in range(ATTEMPTS):
            domain_id = domain(slot, attempt)
            proc = subprocess.Popen(command(scenario_path, run_dir, domain_id, *args), cwd=ROOT,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            live = cls(proc, run_dir, domain_id, [])
            for line in proc.stdout:
                live.seen.append(line)
                if line.startswith('run dir '):
                    return live
            _, err = proc.communicate(timeout=60)
            if IN_USE not in err:
                raise AssertionError(f'the run did not start:\n{"".join(live.seen)}{err}')
        raise AssertionError(f'no free ROS domain after {ATTEMPTS} attempts:\n{err}')

    def wait_sim_time(self, t: float) -> float:
        """Block until a progress line shows sim time >= t [s]; returns that sim time."""
        for line in self.proc.stdout:
            self.seen.append(line)
            if line.startswith('sim time '):
                now = float(line.split()[2])
                if now >= t:
                    return now
        raise AssertionError(f'the run ended before sim time {t} s:\n{"".join(self.seen)}{self.proc.stderr.read()}')

    def pids(self) -> dict[str, int]:
        return {name: n['pid'] for name, n in json.loads((self.run_dir / 'nodes.json').read_text()).items()}

    def kill(self, node: str) -> None:
        os.kill(self.pids()[node], signal.SIGKILL)

    def finish(self, timeout: float = 90.0) -> Run:
        try:
            out, err = self.proc.communicate(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
        return Run(self.proc.returncode, ''.join(self.seen) + out, err, self.run_dir)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def steps(t: np.ndarray) -> np.ndarray:
    """Control-step indices k of sim times t = k Ts."""
    return np.rint(np.asarray(t) / CONTROL_PERIOD_S).astype(int)


def hold_steps(truth: dict[str, np.ndarray]) -> np.ndarray:
    """Indices k of the steps the plant took under its safe default (watchdog hold): the truth row of
    t_(k+1) carries the counters after step k."""
    k = steps(truth['t'])
    held = np.diff(truth['watchdog_holds']) > 0
    return k[1:][held] - 1


def periods_to_safe_state(truth: dict[str, np.ndarray], last_answer_k: int) -> int | None:
    """Control periods from the victim's last answered step to the first step from which every step the
    plant took was a safe-default hold (None if the run ended before any)."""
    k_all = steps(truth['t'])[:-1]            # steps the plant took
    after = k_all[k_all > last_answer_k]
    held = set(hold_steps(truth).tolist())
    first = None
    for k in reversed(after.tolist()):
        if k not in held:
            break
        first = k
    return None if first is None else first - last_answer_k


def run_together(runs: list[tuple[Path, Path, int, tuple[str, ...]]], parallel: int = 4,
                 timeout: float = 200.0) -> list[Run]:
    """`piperack run`s (scenario, run dir, slot, arguments), ``parallel`` at a time, each in its own domain:
    the runs spend most of their wall time starting processes and waiting, so several overlap well."""
    results: list[Run | None] = [None] * len(runs)
    for attempt in range(ATTEMPTS):
        todo = [i for i, r in enumerate(results) if r is None]
        for chunk in range(0, len(todo), parallel):
            procs = {i: subprocess.Popen(command(runs[i][0], runs[i][1], domain(runs[i][2], attempt), *runs[i][3]),
                                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                     for i in todo[chunk:chunk + parallel]}
            for i, proc in procs.items():
                out, err = proc.communicate(timeout=timeout)
                if IN_USE not in err:
                    results[i] = Run(proc.returncode, out, err, runs[i][1])
        if all(r is not None for r in results):
            break
    assert all(r is not None for r in results), 'no free ROS domain'
    return results
