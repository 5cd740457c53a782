"""A malformed endpoint, an invalid regex or a missing type stops the bridge at start-up: exit code 2
and a message naming the parameter (the processes are started as a user would)."""
from __future__ import annotations

import subprocess

import pytest

from bridge_helpers import PYTHON, REPO, bridge_args, ros_env, write_bridge_params

pytestmark = pytest.mark.timeout(60)


@pytest.mark.parametrize('bridge, message', [
    ({'listen': ['tcp/127.0.0.1']}, "bridge: listen[0]: malformed endpoint 'tcp/127.0.0.1'"),
    ({'mode': 'client', 'connect': ['tcp/localhost:99999']}, 'bridge: connect[0]: malformed endpoint'),
    ({'allow': ['/joint_states', '/rover/(odom']}, "bridge: allow[1]: invalid regular expression '/rover/(odom'"),
    ({'max_frequencies': ['/probe/wrench=fast']}, 'bridge: max_frequencies:'),
    ({'zenoh_to_ros': ['/cmd']}, 'bridge: zenoh_to_ros[0]: '),
    ({'zenoh_to_ros': ['/cmd=foo_msgs/msg/Bar']}, "bridge.zenoh_to_ros[0]: type 'foo_msgs/msg/Bar' not found"),
    ({'zenoh_config': '/nonexistent/zenoh.json5'}, "zenoh configuration file '/nonexistent/zenoh.json5' not found"),
])
def test_bridge_refuses_bad_configuration(tmp_path, bridge, message):
    params = write_bridge_params(tmp_path / 'bad.yaml', **bridge)
    done = subprocess.run(bridge_args(params), env=ros_env(), cwd=REPO, capture_output=True, text=True,
                          timeout=50)
    assert done.returncode == 2, done.stderr
    assert message in done.stderr
    assert str(params) in done.stderr or 'zenoh configuration file' in message


@pytest.mark.parametrize('args, message', [
    (['zenoh-router', '--listen', 'tcp/127.0.0.1'], "--listen: malformed endpoint 'tcp/127.0.0.1'"),
    (['telemetry', '--connect', '127.0.0.1:7447'], "malformed endpoint '127.0.0.1:7447'"),
])
def test_cli_refuses_malformed_endpoints(args, message):
    done = subprocess.run([PYTHON, '-m', 'piperack.cli.main', *args], cwd=REPO, capture_output=True, text=True,
                          timeout=50)
    assert done.returncode == 2
    assert message in done.stderr
