"""The environment of a run's node processes (piperack.launch.supervisor.isolated_env)."""
from __future__ import annotations

from pathlib import Path

from piperack.launch.supervisor import isolated_env
from piperack.runtime.dds import fastdds_profile


def test_a_run_gets_piperacks_discovery_profile_unless_one_is_named(tmp_path):
    env = isolated_env(42, tmp_path, base={'PATH': '/usr/bin', 'ROS_LOCALHOST_ONLY': '1'})
    assert env['ROS_DOMAIN_ID'] == '42' and env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_LOCALHOST_ONLY' not in env
    profile = Path(env['FASTRTPS_DEFAULT_PROFILES_FILE'])
    assert profile.parent == tmp_path and env['FASTDDS_DEFAULT_PROFILES_FILE'] == str(profile)
    assert profile.read_text() == fastdds_profile()
    own = isolated_env(42, tmp_path / 'own', base={'FASTDDS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'})
    assert own['FASTDDS_DEFAULT_PROFILES_FILE'] == '/etc/mine.xml' and 'FASTRTPS_DEFAULT_PROFILES_FILE' not in own
    assert not (tmp_path / 'own').exists()
