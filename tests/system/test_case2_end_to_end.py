"""Case 2 (Sec. 8.2) end to end, once (module fixture), several claims checked on its summary.

Claims: the probe reaches its pose under pipe 2 (< 5 mm), force RMSE per plateau < 0.3 N once each
ramp has settled, overshoot < 10 %, min obstacle distance >= 0.03 m, no unplanned contacts, theta
steady-state error <= 0.0269 rad (the paper's figure), no fall.
"""
from __future__ import annotations

import numpy as np
import pytest

from piperack.core import config
from piperack.launch import run as launch_run

from system_helpers import piperack_run, scenario, summary_differences

pytestmark = [pytest.mark.ros, pytest.mark.slow]
PAPER_THETA_SS_RAD = 0.0269


@pytest.fixture(scope='module')
def case2(tmp_path_factory):
    run = piperack_run(scenario('case2_inspection.yaml'), tmp_path_factory.mktemp('case2'), slot=2)
    assert run.returncode == 0, run.stdout + run.stderr
    print(run.stdout)
    return run


@pytest.fixture(scope='module')
def summary(case2):
    return case2.summary


def test_ran_to_the_end_in_lockstep_without_fall(summary):
    assert summary['fell'] is False, summary['fall_reason']
    steps = summary['steps']
    assert steps == 4351 and summary['samples'] == {'truth': steps, 'mpc': steps, 'arm': steps}
    assert summary['lockstep_timeouts'] == 0 and summary['watchdog_holds'] == 0
    assert summary['seed'] == 7 and summary['mode'] == 'lockstep'


def test_probe_reaches_its_pose_under_pipe_2(case2):
    """At the end of the planned motion (the last step before the force reference leaves 0 N:
    summary.json's ee_pose_reached_error_m) the probe tip is at its planned pose under pipe 2; in the
    force phase it stays there in the motion-controlled directions (x, y of W), while along the probing
    axis (z, up) it closes the planner's standoff onto the pipe under force control (that part of
    ee_final_position_error_m is the standoff by construction)."""
    arm, truth = case2.series['arm'], case2.series['truth']
    assert case2.summary['ee_pose_reached_error_m'] < 0.005
    tip = np.array([truth['ee_x'][-1], truth['ee_y'][-1]])
    assert np.linalg.norm(tip - np.array([arm['ee_x_des'][-1], arm['ee_y_des'][-1]])) < 0.005
    assert truth['probe_contact'][-1] == 1.0


@pytest.mark.parametrize('plateau', ['3', '6', '9'])
def test_force_tracked_on_each_plateau(summary, plateau):
    assert summary['force_rmse_N'][plateau] is not None
    assert summary['force_rmse_N'][plateau] < 0.3


def test_force_overshoot_below_10_percent(case2):
    f_meas = case2.series['arm']['f_meas_N']
    assert np.max(f_meas) > 0.9 * 9.0   # the probe pressed on pipe 2 up to the last plateau
    assert case2.summary['force_overshoot_N'] < 0.1 * 3.0


def test_no_unplanned_contacts(summary):
    assert summary['unplanned_contacts'] == 0


def test_min_obstacle_distance(case2):
    """Over the whole run, the motion and the pressing on pipe 2 (the link next to the exempt wrist is
    the closest one there: the probe's roll on the approach keeps it clear, docs/ARM_REFERENCE.md)."""
    assert case2.summary['min_obstacle_distance_m'] >= 0.03
    truth, arm = case2.series['truth'], case2.series['arm']
    pressing = arm['f_des_N'] > 0.0
    assert np.any(pressing) and np.min(truth['min_obstacle_distance_m'][pressing]) >= 0.03


def test_theta_steady_state_error_within_the_papers(summary):
    assert summary['theta_ss_error_rad'] <= PAPER_THETA_SS_RAD
    print(f"theta steady-state error {summary['theta_ss_error_rad']:.4f} rad (paper {PAPER_THETA_SS_RAD}, "
          f"aim {PAPER_THETA_SS_RAD / 2:.4f})")


def test_summary_equals_the_committed_values(summary, pytestconfig):
    """The run's summary.json, wall-clock and CPU entries aside, equals the values committed in
    tests/system/expected_summaries.json: a lockstep run is deterministic, so a change that alters any
    metric, count or sample of this scenario fails here (regenerate deliberately with
    ``pytest tests/system --update-expected-summaries``, review the diff, commit it)."""
    differing = summary_differences(pytestconfig, 'case2_inspection', summary)
    assert not differing, differing


def test_nominal_scenario_differs_only_in_noise_and_model_mass():
    robust = config.flatten({n: p for n, p in config.read_parameter_file(scenario('case2_inspection.yaml')).items()})
    nominal = config.flatten({n: p for n, p in config.read_parameter_file(scenario('case2_nominal.yaml')).items()})
    differ = {k for k in robust.keys() | nominal.keys() if robust.get(k) != nominal.get(k)}
    assert differ == {'/**.scenario.name', '/**.mpc.mass_scale', 'plant_node.plant.noise.theta'}
    assert robust['/**.mpc.mass_scale'] == 1.5 and nominal['/**.mpc.mass_scale'] == 1.0
    assert robust['plant_node.plant.noise.theta'] == 0.01 and nominal['plant_node.plant.noise.theta'] == 0.0
    # and each file is a whole scenario on its own: `piperack run` builds every node's sections from it
    # strictly and the values two nodes share agree (a ConfigError otherwise), for the same nodes
    nodes = {name: launch_run.prepare(launch_run.RunOptions(scenario(name))).nodes
             for name in ('case2_inspection.yaml', 'case2_nominal.yaml')}
    assert nodes['case2_nominal.yaml'] == nodes['case2_inspection.yaml']
