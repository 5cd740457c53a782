"""Case 2 (Sec. 8.2) end to end, once (module fixture), several claims checked on its summary.

Claims: the probe reaches its pose under pipe 2 (< 5 mm), force RMSE per plateau < 0.3 N once each
ramp has settled, overshoot < 10 %, min obstacle distance >= 0.03 m, no unplanned contacts, theta
steady-state error <= 0.0269 rad (the paper's figure), no fall.
"""
from __future__ import annotations

import pytest
import yaml

from piperack.core import config
from system_helpers import piperack_run, scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
PAPER_THETA_SS_RAD = 0.0269


@pytest.fixture(scope='module')
def case2(tmp_path_factory):
    run = piperack_run(scenario('case2_inspection.yaml'), tmp_path_factory.mktemp('case2'), domain=2)
    assert run.returncode == 0, run.stdout + run.stderr
    print(run.stdout)
    return run.summary


def test_ran_to_the_end_in_lockstep_without_fall(case2):
    assert case2['fell'] is False, case2['fall_reason']
    assert case2['steps'] == 4201 and case2['samples'] == {'truth': 4201, 'mpc': 4201, 'arm': 4201}
    assert case2['lockstep_timeouts'] == 0 and case2['watchdog_holds'] == 0
    assert case2['seed'] == 7 and case2['mode'] == 'lockstep'


def test_probe_reaches_its_pose_under_pipe_2(case2):
    assert case2['ee_final_position_error_m'] < 0.005


@pytest.mark.parametrize('plateau', ['3', '6', '9'])
def test_force_tracked_on_each_plateau(case2, plateau):
    assert case2['force_rmse_N'][plateau] is not None
    assert case2['force_rmse_N'][plateau] < 0.3


def test_force_overshoot_below_10_percent(case2):
    assert case2['force_overshoot_N'] < 0.1 * 3.0


def test_no_collision(case2):
    assert case2['min_obstacle_distance_m'] >= 0.03
    assert case2['unplanned_contacts'] == 0


def test_theta_steady_state_error_within_the_papers(case2):
    assert case2['theta_ss_error_rad'] <= PAPER_THETA_SS_RAD
    print(f"theta steady-state error {case2['theta_ss_error_rad']:.4f} rad (paper {PAPER_THETA_SS_RAD}, "
          f"aim {PAPER_THETA_SS_RAD / 2:.4f})")


def test_nominal_scenario_differs_only_in_noise_and_model_mass():
    robust = config.flatten({n: p for n, p in config.read_parameter_file(scenario('case2_inspection.yaml')).items()})
    nominal = config.flatten({n: p for n, p in config.read_parameter_file(scenario('case2_nominal.yaml')).items()})
    differ = {k for k in robust.keys() | nominal.keys() if robust.get(k) != nominal.get(k)}
    assert differ == {'/**.scenario.name', '/**.mpc.mass_scale', 'plant_node.plant.noise.theta'}
    assert robust['/**.mpc.mass_scale'] == 1.5 and nominal['/**.mpc.mass_scale'] == 1.0
    assert robust['plant_node.plant.noise.theta'] == 0.01 and nominal['plant_node.plant.noise.theta'] == 0.0
    assert yaml.safe_load(scenario('case2_nominal.yaml').read_text())  # valid YAML on its own
