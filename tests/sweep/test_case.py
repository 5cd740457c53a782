"""A case on a worker always returns a row: ok, error or timeout."""
from __future__ import annotations

from piperack import resources
from piperack.sweep.case import STATUS_ERROR, STATUS_OK, STATUS_TIMEOUT, CaseTask, flatten, run_case

CASE1 = str(resources.config_path('case1_stabilization.yaml'))


def task(assignments, time_limit_s=60.0, scenario=CASE1) -> CaseTask:
    return CaseTask(3, 'abc', {'theta_0': -0.1}, scenario, tuple(assignments), time_limit_s)


def test_flatten_joins_nested_metrics():
    assert flatten({'force_rmse_N': {'3': None, '6': 0.1}, 'fell': False, 'overrides': {'a': 1},
                    'restarts': [1, 2]}) == {'force_rmse_N_3': None, 'force_rmse_N_6': 0.1, 'fell': False,
                                             'restarts': '[1, 2]'}


def test_ok_row_has_the_inputs_and_the_summary():
    row = run_case(task(['run.duration=0.05']))
    assert row['status'] == STATUS_OK and row['error'] is None
    assert row['case'] == 3 and row['theta_0'] == -0.1 and row['set'] == '--set run.duration=0.05'
    assert row['steps'] == 6 and row['fell'] is False and 'mpc_solve_ms_median' in row


def test_a_raising_case_and_a_slow_case_are_rows():
    row = run_case(task(['run.duration=0.05'], scenario='missing.yaml'))
    assert row['status'] == STATUS_ERROR and 'missing.yaml' in row['error']
    row = run_case(task(['run.duration=5.0'], time_limit_s=0.2))
    assert row['status'] == STATUS_TIMEOUT and 'wall time limit of 0.2 s' in row['error']
