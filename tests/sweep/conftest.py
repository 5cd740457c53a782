"""A tiny Case 1 sweep shared by the sweep tests: 4 cases of 0.3 s."""
from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY = """\
base: case1_stabilization.yaml
duration: 0.3
time_limit_s: 60
axes:
  theta_0:
    keys: [plant.initial_theta, scenario.initial_theta]
    values: [-0.1, 0.3]
  theta_dot_0:
    key: plant.initial_theta_dot
    from: 0.0
    to: 1.5
    n: 2
report:
  bound: true
  marks:
    - {label: Case 1, at: {theta_0: -0.1745, theta_dot_0: 0.0}}
"""
# Columns that differ between two runs of the same case: where and how fast it ran.
TIMING_COLUMNS = ('wall_s', 'worker', 'real_time_factor', 'mpc_solve_ms_median', 'mpc_solve_ms_p99',
                  'controller_step_ms_median', 'controller_step_ms_p99')


def comparable(table) -> list[dict]:
    """The table's rows without the timing columns."""
    keep = [c for c in table.column_names if c not in TIMING_COLUMNS]
    return table.select(keep).to_pylist()


@pytest.fixture(scope='session')
def tiny_spec(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp('spec') / 'tiny.yaml'
    path.write_text(TINY)
    return path


@pytest.fixture(scope='session')
def local_sweep(tiny_spec, tmp_path_factory):
    """The tiny sweep run once on a local cluster of 2 workers: (output dir, result)."""
    from piperack.sweep.runner import run_sweep
    from piperack.sweep.spec import load_spec

    out = tmp_path_factory.mktemp('local')
    return out, run_sweep(load_spec(tiny_spec), out, workers=2)
