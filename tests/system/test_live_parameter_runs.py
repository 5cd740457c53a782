"""Live parameters on running Case 1 and Case 2, through the nodes' own ROS 2 parameter services.

A client node of this test process in the run's ROS domain calls ``/NODE/set_parameters`` and
``/NODE/get_parameters`` as ``ros2 param set`` would: a fixed parameter and bad values are refused
with the reason and change nothing; the MPC's wheel limit lowered mid-run bounds the MPC from then on
(and the arm controller follows it); a force plateau raised from 6 to 7 N mid-run is reached by a
ramp and tracked; the bag holds the /parameter_events message and summary.json the change.  And a
change scheduled at a sim time (``--set-at``) gives bit-identical summaries in two lockstep runs.
"""
from __future__ import annotations

import math
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from piperack import interface

from system_helpers import ROOT, Run, ServiceCaller, behaviour, command, domain, piperack_run, scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
CASE1_SLOT, CASE2_SLOT, SCHEDULED_SLOT = 24, 25, 29


class ParameterClient(ServiceCaller):
    """A node in the run's domain: the sim clock, and set/get through a node's parameter services."""

    def __init__(self, slot: int) -> None:
        super().__init__(domain(slot), 'parameter_test_client')
        from rosgraph_msgs.msg import Clock
        self.sim_s = 0.0
        self.node.create_subscription(Clock, '/clock', self._on_clock, 10)
        self.proc: subprocess.Popen | None = None   # the run, once started

    def _on_clock(self, msg) -> None:
        self.sim_s = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def wait_sim(self, t: float, timeout: float = 300.0) -> float:
        """Until the run's sim time reaches ``t`` [s]; fails when the run ends first."""
        deadline = time.monotonic() + timeout
        while self.sim_s < t:
            assert self.proc is None or self.proc.poll() is None, \
                f'the run ended at sim time {self.sim_s} s: {self.proc.communicate()}'
            assert time.monotonic() < deadline, f'sim time stayed at {self.sim_s} s (waiting for {t} s)'
            time.sleep(0.01)
        return self.sim_s

    def set(self, node: str, name: str, value):
        """The SetParametersResult of one set."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return self.call(SetParameters, f'/{node}/set_parameters', request).results[0]

    def get(self, node: str, name: str):
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        response = self.call(GetParameters, f'/{node}/get_parameters', GetParameters.Request(names=[name]))
        value = parameter_value_to_python(response.values[0])
        return list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') else value


def _run_with_client(slot: int, run_dir: Path, scenario_path: Path, *args: str, act) -> Run:
    """``piperack run`` in domain ``slot`` with ``act(client)`` called while it runs."""
    client = ParameterClient(slot)
    proc = client.proc = subprocess.Popen(command(scenario_path, run_dir, slot, '--quiet', *args), cwd=ROOT,
                                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        act(client)
        out, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        client.close()
    return Run(proc.returncode, out, err, run_dir)


def _assert_refused(client: ParameterClient, node: str, name: str, value, reason: str) -> None:
    before = client.get(node, name)
    result = client.set(node, name, value)
    assert not result.successful and reason in result.reason, (name, value, result.reason)
    assert client.get(node, name) == before


def test_case1_fixed_and_bad_values_refused_and_the_wheel_limit_lowered_live(tmp_path):
    seen: dict[str, float] = {}

    def act(client: ParameterClient) -> None:
        client.wait_sim(0.5)
        _assert_refused(client, interface.MPC, 'mpc.horizon', 3,
                        'mpc.horizon is fixed at start: restart the run with --set mpc.horizon=VALUE')
        _assert_refused(client, interface.MPC, 'mpc.wheel_torque_limit', math.nan, 'must be finite')
        _assert_refused(client, interface.MPC, 'mpc.wheel_torque_limit', 1.5,
                        '(plant_node:plant.wheel_torque_limit = 1)')
        _assert_refused(client, interface.MPC, 'mpc.wheel_torque_limit', 'low', 'expected a number')
        _assert_refused(client, interface.ARM, 'mpc.wheel_torque_limit', 0.8, 'live on mpc_node only')
        seen['before'] = client.sim_s
        assert client.set(interface.MPC, 'mpc.wheel_torque_limit', 0.8).successful
        seen['after'] = client.sim_s
        assert client.get(interface.MPC, 'mpc.wheel_torque_limit') == 0.8
        assert client.sim_s < 8.0, 'the run went on too far for the change to be seen'

    run = _run_with_client(CASE1_SLOT, tmp_path / 'run', scenario('case1_stabilization.yaml'), '--duration', '10',
                           act=act)
    assert run.returncode == 0, run.stdout + run.stderr
    changes = run.summary['parameter_changes']
    assert sorted((c['node'], c['name'], c['old'], c['new']) for c in changes) == [   # the arm follows the MPC
        (interface.ARM, 'mpc.wheel_torque_limit', '1', '0.8'), (interface.MPC, 'mpc.wheel_torque_limit', '1', '0.8')]
    t_change = next(c['t'] for c in changes if c['node'] == interface.MPC)
    assert next(c['t'] for c in changes if c['node'] == interface.ARM) >= t_change
    assert seen['before'] - 0.05 <= t_change <= seen['after'] + 1.0
    mpc = run.series['mpc']
    after = mpc['t'] >= t_change
    assert after.any() and (~after).any()
    assert np.all(mpc['wheel_limit'][~after] == 1.0) and np.all(mpc['wheel_limit'][after] == 0.8)
    assert np.all(np.abs(mpc['u_tau1'][after]) <= 0.8 + 1e-6) and np.all(np.abs(mpc['u_tau2'][after]) <= 0.8 + 1e-6)
    assert run.summary['fell'] is False


def test_case2_force_plateau_raised_live_is_ramped_tracked_recorded(tmp_path):
    """The 6 N plateau held from 17 s (ramps at 13 and 15 s, the 9 N one late) raised to 7 N at t >= 17.5 s."""
    seen: dict[str, float] = {}

    def act(client: ParameterClient) -> None:
        client.wait_sim(17.5)
        seen['at'] = client.sim_s
        assert client.set(interface.ARM, 'scenario.force_reference.levels_N', [3.0, 7.0, 9.0]).successful
        assert client.sim_s < 21.0, 'the run went past the plateau before the set was answered'
        _assert_refused(client, interface.ARM, 'arm_reference.contact_s', 2.0, 'fixed at start')
        _assert_refused(client, interface.ARM, 'scenario.force_reference.levels_N', [3.0, 7.0], 'expected 3 values')
        _assert_refused(client, interface.ARM, 'scenario.force_reference.levels_N', [3.0, 13.0, 9.0], 'is outside')

    run = _run_with_client(CASE2_SLOT, tmp_path / 'run', scenario('case2_inspection.yaml'), '--duration', '24',
                           '--set', 'scenario.force_reference.ramp_start_s=[13.0,15.0,40.0]',
                           '--bag-dir', str(tmp_path / 'bags'), act=act)
    assert run.returncode == 0, run.stdout + run.stderr
    s = run.summary
    (change,) = s['parameter_changes']
    assert (change['node'], change['name'], change['old'], change['new']) == (
        interface.ARM, 'scenario.force_reference.levels_N', '[3, 6, 9]', '[3, 7, 9]')
    assert seen['at'] - 0.05 <= change['t'] <= 21.0
    arm = run.series['arm']
    f_des = arm['f_des_N']
    assert np.max(np.abs(np.diff(f_des))) < 0.03          # ramped (1.9 N/s at most), never a step
    assert f_des[-1] == 7.0
    assert s['force_rmse_N']['7'] < 0.3 and s['force_rmse_N']['6'] < 0.3
    assert s['fell'] is False and s['constraint_violations'] == 0

    from rosbags.highlevel import AnyReader
    (bag,) = (tmp_path / 'bags').iterdir()
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == '/parameter_events']
        assert connections, 'the bag has no /parameter_events'
        events = [reader.deserialize(raw, conn.msgtype) for conn, _, raw in reader.messages(connections)]
    changed = [(e.node, p.name, list(p.value.double_array_value)) for e in events for p in e.changed_parameters]
    assert ('/arm_controller_node', 'scenario.force_reference.levels_N', [3.0, 7.0, 9.0]) in changed


def test_a_scheduled_change_gives_bit_identical_summaries(tmp_path):
    args = ('--duration', '3', '--set-at', '1.0:mpc.wheel_torque_limit=0.7',
            '--set-at', '0.5:plant.noise.theta=0.02', '--set-at', '2.0:arm_controller.k_p=200')
    runs = [piperack_run(scenario('case1_stabilization.yaml'), tmp_path / f'run{k}', SCHEDULED_SLOT, *args)
            for k in range(2)]
    for run in runs:
        assert run.returncode == 0, run.stdout + run.stderr
    first, second = (behaviour(r.summary) for r in runs)
    assert first == second
    assert '[plant_node] OK: parameter plant.noise.theta: 0 -> 0.02 at t=0.500 s' in runs[0].stdout   # as it happens
    assert [(c['t'], c['node'], c['name'], c['new']) for c in first['parameter_changes']] == [
        (0.5, interface.PLANT, 'plant.noise.theta', '0.02'),
        (1.0, interface.ARM, 'mpc.wheel_torque_limit', '0.7'), (1.0, interface.MPC, 'mpc.wheel_torque_limit', '0.7'),
        (2.0, interface.ARM, 'arm_controller.k_p', '200')]
    series = [r.series for r in runs]
    for key, column in (('mpc', 'u_tau1'), ('mpc', 'theta'), ('arm', 'ee_pos_err_m')):   # not the wall-clock ones
        assert np.array_equal(series[0][key][column], series[1][key][column]), (key, column)
