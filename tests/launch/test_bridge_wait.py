"""Which topics the launcher waits for the bridge's subscription on (piperack.launch.run.bridge_forwards):
the ones its allow/deny lists select, never its Zenoh -> ROS topics; none without a bridge; a malformed
bridge block is a configuration error before any process starts."""
from __future__ import annotations

import pytest
import yaml

from piperack import resources
from piperack.core.config import ConfigError
from piperack.launch.prepare import RunOptions, prepare
from piperack.launch.run import bridge_forwards

CASE1 = resources.config_path('case1_stabilization.yaml')


def _bridge_file(tmp_path, **bridge):
    path = tmp_path / 'bridge.yaml'
    path.write_text(yaml.safe_dump({'zenoh_bridge_node': {'ros__parameters': {'bridge': bridge}}}))
    return path


def test_no_bridge_nothing_to_wait_for():
    assert bridge_forwards(prepare(RunOptions(scenario=CASE1))) is None


def test_the_bridge_selection_decides(tmp_path):
    path = _bridge_file(tmp_path, allow=['/rover1/.*'], deny=['/rover1/clock'],
                        zenoh_to_ros=['/rover1/joint_states=sensor_msgs/msg/JointState'])
    forwards = bridge_forwards(prepare(RunOptions(scenario=CASE1, bridge=path)))
    assert forwards('/rover1/plant/truth')
    assert not forwards('/rover1/clock')          # denied
    assert not forwards('/plant/truth')           # not allowed
    assert not forwards('/rover1/joint_states')   # written into ROS by the bridge, never forwarded


def test_a_malformed_bridge_block_is_a_config_error(tmp_path):
    scenario = prepare(RunOptions(scenario=CASE1, bridge=_bridge_file(tmp_path, allow=['/rover/(odom'])))
    with pytest.raises(ConfigError, match=r'zenoh_bridge_node\.bridge.*allow\[0\].*invalid regular expression'):
        bridge_forwards(scenario)
