"""A run under a namespace: every topic moves, nothing else changes (piperack run --namespace)."""
from __future__ import annotations

import json

import pytest
from rosbags.highlevel import AnyReader

from piperack import interface
from piperack.bag.analyze import bag_metrics, read_bag

from system_helpers import piperack_run, scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
CASE1 = 'case1_stabilization.yaml'
# Wall-clock and bookkeeping entries differ between any two runs; every metric must not.
RUN_SPECIFIC = {'wall_time_s', 'run_dir', 'real_time_factor', 'cpu_ms_per_step', 'command_wait_ms',
                'plant_step_ms', 'mpc_solve_ms', 'controller_step_ms', 'scenario'}


def _summary(run_dir):
    return json.loads((run_dir / 'summary.json').read_text())


def test_namespace_moves_every_topic_and_keeps_the_summary(tmp_path):
    plain = piperack_run(scenario(CASE1), tmp_path / 'plain', 16, '--duration', '1.0')
    assert plain.returncode == 0, plain.stdout + plain.stderr
    spaced = piperack_run(scenario(CASE1), tmp_path / 'spaced', 17, '--duration', '1.0', '--namespace', 'robot1',
                          '--bag-dir', str(tmp_path / 'bags'))
    assert spaced.returncode == 0, spaced.stdout + spaced.stderr
    assert 'namespace /robot1' in spaced.stdout
    (bag,) = [p for p in (tmp_path / 'bags').iterdir() if p.is_dir()]
    with AnyReader([bag]) as reader:
        topics = {c.topic for c in reader.connections}
        events = [c for c in reader.connections if c.topic == interface.PARAMETER_EVENTS]
        event_nodes = {reader.deserialize(raw, c.msgtype).node for c, _, raw in reader.messages(events)} \
            if events else set()
    assert '/robot1/joint_states' in topics and '/robot1/plant/truth' in topics and '/robot1/clock' in topics
    # rcl's /parameter_events is absolute in every namespace: only the events of the run's nodes are kept.
    assert all(t.startswith('/robot1/') for t in topics - {interface.PARAMETER_EVENTS}), sorted(topics)
    assert all(n.startswith('/robot1/') for n in event_nodes), event_nodes
    a, b = _summary(tmp_path / 'plain'), _summary(tmp_path / 'spaced')
    differing = {k for k in a.keys() | b.keys() if k not in RUN_SPECIFIC and a.get(k) != b.get(k)}
    assert not differing, {k: (a.get(k), b.get(k)) for k in differing}
    data = read_bag(bag)           # the bag tools find the series under the run's namespace
    assert data.namespace == '/robot1'
    assert bag_metrics(data)['theta_ss_error_rad'] == b['theta_ss_error_rad']


def test_a_bad_namespace_is_a_config_error(tmp_path):
    run = piperack_run(scenario(CASE1), tmp_path / 'bad', 18, '--duration', '0.5', '--namespace', '9robot')
    assert run.returncode == 2
    assert '--namespace' in run.stderr and 'ROS name' in run.stderr
