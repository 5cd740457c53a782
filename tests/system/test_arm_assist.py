"""Arm assist, the paper's central claim, in the physics plant with real processes: with the wheels
limited so that they cannot hold the rover against the probe's 9 N on pipe 2 (config/arm_assist.yaml),
the run falls with F_p disabled (--set mpc.use_arm_force=false) and is held with it enabled.  The two runs
go once and together (module fixture), each read by its claims and by the regression test of its summary."""
from __future__ import annotations

import numpy as np
import pytest

from piperack.core import config

from system_helpers import piperack_runs, scenario, summary_differences

pytestmark = [pytest.mark.ros, pytest.mark.slow]

RAMP_START_S = 13.0


def test_arm_assist_is_case2_nominal_but_for_the_marked_values():
    def flat(name):
        return config.flatten(dict(config.read_parameter_file(scenario(name))))
    nominal, assist = flat('case2_nominal.yaml'), flat('arm_assist.yaml')
    differ = {k for k in nominal.keys() | assist.keys() if nominal.get(k) != assist.get(k)}
    assert differ == {'/**.scenario.name', '/**.scenario.force_reference.levels_N',
                      '/**.scenario.force_reference.ramp_start_s', '/**.run.duration', '/**.mpc.wheel_torque_limit',
                      'plant_node.plant.wheel_torque_limit',
                      'arm_controller_node.arm_controller.stabilization.contact_assist'}
    assert assist['/**.scenario.force_reference.ramp_start_s'] == [RAMP_START_S]
    assert assist['/**.mpc.wheel_torque_limit'] == assist['plant_node.plant.wheel_torque_limit'] == 0.55


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """The run without F_p and the run with it, at once (slots 3 and 4)."""
    return piperack_runs([(scenario('arm_assist.yaml'), tmp_path_factory.mktemp('without') / 'run', 3,
                           '--set', 'mpc.use_arm_force=false'),
                          (scenario('arm_assist.yaml'), tmp_path_factory.mktemp('with') / 'run', 4)])


@pytest.fixture(scope='module')
def without_arm_force(runs):
    run = runs[0]
    assert run.returncode == 0, run.stdout + run.stderr
    return run


@pytest.fixture(scope='module')
def with_arm_force(runs):
    run = runs[1]
    assert run.returncode == 0, run.stdout + run.stderr
    return run


def test_falls_without_arm_force(without_arm_force):
    run = without_arm_force
    s = run.summary
    assert s['overrides'] == {'mpc.use_arm_force': False}
    assert s['fell'] is True, s
    series = run.series
    assert max(abs(v) for v in series['mpc']['u_fp']) == 0.0
    assert not np.any(series['arm']['f_assist_N'])
    # it falls when the pressing force, not the start, exceeds the wheels
    fell_at = series['truth']['t'][np.argmax(series['truth']['fell'] > 0)]
    assert fell_at > RAMP_START_S + 1.0, s['fall_reason']


def test_held_with_arm_force(with_arm_force):
    run = with_arm_force
    s = run.summary
    assert s['fell'] is False, s['fall_reason']
    assert abs(s['theta_final_rad']) < 1e-3
    assert s['constraint_violations'] == 0
    assert s['unplanned_contacts'] == 0
    arm, truth = run.series['arm'], run.series['truth']
    pressing = arm['t'] > RAMP_START_S + 3.0
    # the MPC's F_p is realised as a smaller pressing force (the wheels cannot carry 9 N's moment) ...
    assert arm['f_assist_N'][pressing].max() < -0.3
    # ... and the probe stays in contact, pressing with what the wheels can hold (the pipe's push on the
    # probe is along -z of B)
    assert np.all(-truth['probe_force_z_N'][truth['t'] > RAMP_START_S + 3.0] > 6.0)


@pytest.mark.parametrize('name, run', [('arm_assist', 'with_arm_force'),
                                       ('arm_assist_without_arm_force', 'without_arm_force')])
def test_summary_equals_the_committed_values(request, pytestconfig, name, run):
    """The run's summary.json, wall-clock and CPU entries aside, equals the values committed in
    tests/system/expected_summaries.json: a lockstep run is deterministic, so a change that alters any
    metric, count or sample of this scenario fails here (regenerate deliberately with
    ``pytest tests/system --update-expected-summaries``, review the diff, commit it)."""
    differing = summary_differences(pytestconfig, name, request.getfixturevalue(run).summary)
    assert not differing, differing
