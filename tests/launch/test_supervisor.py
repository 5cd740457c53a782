"""The environment of a run's node processes (piperack.launch.supervisor.isolated_env)."""
from __future__ import annotations

from pathlib import Path

from piperack.launch.supervisor import isolated_env
from piperack.runtime.dds import fastdds_profile


def test_a_run_gets_piperacks_loopback_environment_unless_a_profile_of_its_own_is_named(tmp_path):
    env = isolated_env(42, tmp_path, base={'PATH': '/usr/bin', 'ROS_LOCALHOST_ONLY': '1',
                                           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
    assert env['ROS_DOMAIN_ID'] == '42' and 'ROS_LOCALHOST_ONLY' not in env
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET' and env['ROS_STATIC_PEERS'] == '127.0.0.1'
    profile = Path(env['FASTRTPS_DEFAULT_PROFILES_FILE'])
    assert profile.parent == tmp_path and env['FASTDDS_DEFAULT_PROFILES_FILE'] == str(profile)
    assert profile.read_text() == fastdds_profile('127.0.0.1')
    # the test suite names the same environment for its own participants: the run joins it
    again = isolated_env(43, tmp_path / 'again', base=dict(env))
    assert again['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET' and again['ROS_STATIC_PEERS'] == '127.0.0.1'
    # a profile of the user's is kept, with rmw's host-only discovery
    own = isolated_env(42, tmp_path / 'own', base={'FASTDDS_DEFAULT_PROFILES_FILE': '/etc/mine.xml',
                                                   'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
                                                   'ROS_STATIC_PEERS': '192.0.2.7'})
    assert own['FASTDDS_DEFAULT_PROFILES_FILE'] == '/etc/mine.xml' and 'FASTRTPS_DEFAULT_PROFILES_FILE' not in own
    assert own['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST' and 'ROS_STATIC_PEERS' not in own
    assert not (tmp_path / 'own').exists()
