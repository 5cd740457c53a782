"""The in-process Case 2 loop: the launcher's effective scenario, the summary's columns, the overrides."""
from __future__ import annotations

from piperack import resources
from piperack.launch.inprocess import PARTS, run_inprocess


def test_case2_in_one_process_short():
    r = run_inprocess(resources.config_path('case2_inspection.yaml'), ['plant.solver_iterations=10'], 0.1)
    s = r.summary
    assert s['steps'] == 11 and s['solver_iterations'] == 10 and s['overrides'] == {
        'plant.solver_iterations': 10, 'run.duration': 0.1, 'run.mode': 'lockstep'}
    assert not s['fell'] and abs(s['theta_initial_rad'] + 0.1745) < 0.02
    assert set(r.part_s) == set(PARTS) and all(len(v) == 10 for v in r.part_s.values())
    assert abs(r.sim_s - 0.1) < 1e-9
    # The arm tracks the plan's first samples: E-E error stays small over 0.1 s.
    assert s['ee_tracking_rmse_m'] < 0.05
    # As the nodes: both controllers answer every state the plant publishes, the last one included.
    assert r.series['mpc']['t'].size == r.series['arm']['t'].size == r.series['truth']['t'].size == 11
