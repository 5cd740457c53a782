"""A latched (TRANSIENT_LOCAL) topic reaches a telemetry client that joins after its only sample."""
from __future__ import annotations

import threading
import time

import pytest
from rosbags.typesys import Stores, get_typestore

from piperack.bridge.synthetic import fields
from piperack.bridge.telemetry import TelemetryClient

from bridge_helpers import PYTHON, bridge_args, client_session, free_port, ros_env, wait_for, write_bridge_params

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(60)]


def test_late_joiner_gets_the_latched_path(processes, tmp_path):
    env = ros_env()
    endpoint = f'tcp/127.0.0.1:{free_port()}'
    params = write_bridge_params(tmp_path / 'bridge.yaml', listen=[endpoint], allow=['/planner/path'])
    processes.start('bridge', bridge_args(params), env)
    publisher = processes.start('publisher', [PYTHON, '-m', 'piperack.bridge.synthetic', '--rate',
                                              '/planner/path=1', '--duration', '0.5', '--linger', '30'], env)
    wait_for(lambda: '"published"' in processes.output(publisher)[0], 30, 'the path published once')
    assert '"/planner/path": 1' in processes.output(publisher)[0]

    session = client_session(endpoint)  # joins after the only sample
    samples, events, lock = [], [], threading.Lock()

    def on_sample(sample):
        with lock:
            samples.append(sample)

    client = TelemetryClient(session, ('/planner/path',), on_sample, events.append)
    t0 = time.monotonic()
    wait_for(lambda: bool(samples), 15, 'the cached path')
    print(f'late joiner got the path after {time.monotonic() - t0:.2f} s')
    states = client.snapshot()
    client.close()
    session.close()
    path = samples[0]['msg']
    expected = fields('/planner/path', 0)
    assert path['header']['frame_id'] == 'world' and len(path['poses']) == 3
    for got, want in zip(path['poses'], expected['poses']):
        assert got['pose'] == want['pose']
    assert states[0].type_hash == get_typestore(Stores.ROS2_JAZZY).hash_rihs01('nav_msgs/msg/Path')
    assert any('route: /planner/path [nav_msgs/msg/Path]' in e for e in events)
