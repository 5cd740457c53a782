"""Helpers of the system tests: `piperack run` as a real subprocess, each run in its own ROS domain.

ROS_DOMAIN_ID values 1..29 belong to these tests, with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (set
by the launcher).  Every test names its own slot 1..29; :func:`domain` rotates the slots by the
session's process id, so two test sessions on one machine are unlikely to share a domain (and the
launcher refuses a domain where another run's plant is already publishing /clock).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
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


def domain(slot: int) -> int:
    """The ROS domain of test slot 1..29 in this session."""
    return 1 + (slot - 1 + os.getpid()) % 29


def command(scenario_path: Path, run_dir: Path, slot: int, *args: str) -> list[str]:
    return [sys.executable, '-m', 'piperack.cli.main', 'run', str(scenario_path), '--run-dir', str(run_dir),
            '--domain-id', str(domain(slot)), *args]


def piperack_run(scenario_path: Path, run_dir: Path, slot: int, *args: str, timeout: float = 400.0) -> Run:
    proc = subprocess.run(command(scenario_path, run_dir, slot, *args), capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)
    return Run(proc.returncode, proc.stdout, proc.stderr, run_dir)
