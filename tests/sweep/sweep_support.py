"""The tiny Case 1 sweep of the sweep tests (4 cases of 0.3 s) and how two of its tables compare."""
from __future__ import annotations

from pathlib import Path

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
