"""piperack's Fast DDS profile (piperack.runtime.dds): every profile's discovery period, the single-host
run's transport (UDP on loopback, no shared memory), and the profile a node started by hand names for
itself."""
from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from piperack import resources
from piperack.deploy.spec import dds_environment, load_deployment
from piperack.launch.supervisor import isolated_env
from piperack.runtime.dds import (
    LEASE_ANNOUNCEMENT_S,
    LOOPBACK,
    fastdds_profile,
    local_dds_environment,
    names_the_local_profile,
    shared_memory_environment,
    use_discovery_profile,
    without_dds_settings,
)

NS = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def _lease_announcement_s(profile_path) -> float:
    period = ET.parse(profile_path).getroot().find('.//f:discovery_config/f:leaseAnnouncement', NS)
    return int(period.find('f:sec', NS).text) + int(period.find('f:nanosec', NS).text) * 1e-9


def test_every_profile_announces_its_participant_every_half_second(tmp_path):
    """Fast DDS's default period is 3 s; a late joiner found an earlier participant only at its next one."""
    d = load_deployment(resources.config_path('deployment_netns.yaml'))
    robot = dds_environment(d, 'plant_host', tmp_path / 'robot')
    local = local_dds_environment(tmp_path / 'local')
    for env in (robot, local):
        assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == env['FASTDDS_DEFAULT_PROFILES_FILE']
        assert _lease_announcement_s(env['FASTRTPS_DEFAULT_PROFILES_FILE']) == pytest.approx(LEASE_ANNOUNCEMENT_S)
    assert LEASE_ANNOUNCEMENT_S == 0.5


def test_a_run_on_one_host_talks_udp_on_loopback_only_with_unicast_discovery(tmp_path):
    """No shared memory (a SIGKILLed peer can block a writer on it; docs/SYSTEM.md), so not rmw's LOCALHOST
    range, which adds shared memory whatever the profile says: SUBNET with 127.0.0.1 as the one static
    peer, and a profile whose only transport is UDPv4 bound to 127.0.0.1."""
    env = local_dds_environment(tmp_path)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET' and env['ROS_STATIC_PEERS'] == LOOPBACK == '127.0.0.1'
    root = ET.parse(env['FASTDDS_DEFAULT_PROFILES_FILE']).getroot()
    assert root.find('.//f:useBuiltinTransports', NS).text == 'false'
    descriptors = root.findall('.//f:transport_descriptor', NS)
    assert [d.find('f:type', NS).text for d in descriptors] == ['UDPv4']
    assert [a.text for a in descriptors[0].findall('f:interfaceWhiteList/f:address', NS)] == ['127.0.0.1']
    used = [t.text for t in root.findall('.//f:participant/f:rtps/f:userTransports/f:transport_id', NS)]
    assert used == [descriptors[0].find('f:transport_id', NS).text]
    assert names_the_local_profile(env)
    assert not names_the_local_profile({'FASTDDS_DEFAULT_PROFILES_FILE': str(tmp_path / 'missing.xml')})
    by_hand = tmp_path / 'by_hand.xml'
    by_hand.write_text(fastdds_profile())
    assert not names_the_local_profile({'FASTRTPS_DEFAULT_PROFILES_FILE': str(by_hand)})


def test_a_node_started_by_hand_keeps_the_builtin_transports():
    """Other ROS tools on the host (their defaults: UDP on every interface, shared memory) find it."""
    root = ET.fromstring(fastdds_profile())
    assert root.find('.//f:useBuiltinTransports', NS) is None and root.find('.//f:transport_descriptor', NS) is None


def test_a_node_started_by_hand_names_the_profile_unless_one_is_named(tmp_path, monkeypatch):
    monkeypatch.setattr('tempfile.tempdir', str(tmp_path))
    environ = {'PATH': '/usr/bin'}
    assert use_discovery_profile(environ) is True
    profile = environ['FASTRTPS_DEFAULT_PROFILES_FILE']
    assert environ['FASTDDS_DEFAULT_PROFILES_FILE'] == profile and profile.startswith(str(tmp_path))
    assert open(profile).read() == fastdds_profile()
    assert [p.name for p in tmp_path.iterdir()] == [profile.rsplit('/', 1)[1]]   # no partial file left
    own = {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}
    assert use_discovery_profile(own) is False and own == {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}


def test_without_a_run_directory_the_local_profile_is_written_once_per_user(tmp_path, monkeypatch):
    """The benchmarks' processes: one file in the temporary directory, whole, the same for every caller."""
    monkeypatch.setattr('tempfile.tempdir', str(tmp_path))
    first, second = local_dds_environment(), local_dds_environment()
    assert first == second and first['ROS_STATIC_PEERS'] == LOOPBACK
    profile = first['FASTDDS_DEFAULT_PROFILES_FILE']
    assert profile.startswith(str(tmp_path)) and open(profile).read() == fastdds_profile(LOOPBACK)
    assert [p.name for p in tmp_path.iterdir()] == [profile.rsplit('/', 1)[1]]   # no partial file left


SHM_PROBE = '''
import time
import rclpy
from std_msgs.msg import Empty
rclpy.init()
node = rclpy.create_node('shm_probe')
node.create_publisher(Empty, '/shm_probe', 1)
node.create_subscription(Empty, '/shm_probe', lambda m: None, 1)
end = time.monotonic() + 0.5
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print(sum('/dev/shm/fastrtps' in line for line in open('/proc/self/maps')))
'''


@pytest.mark.ros
def test_a_node_of_a_run_maps_no_shared_memory_where_localhost_discovery_would(tmp_path):
    """The property the run's environment is for, in a real participant (/proc/self/maps): none of Fast
    DDS's shared-memory segments; the same node under rmw's LOCALHOST range maps them even with the
    same profile (the control: the probe sees them when they are there)."""
    run_env = isolated_env(99, tmp_path / 'run', base=dict(os.environ))
    localhost_env = {**run_env, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    localhost_env.pop('ROS_STATIC_PEERS')

    def mapped(env):
        out = subprocess.run([sys.executable, '-c', SHM_PROBE], env=env, capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        return int(out.stdout.split()[-1])

    assert mapped(run_env) == 0
    assert mapped(localhost_env) > 0


def test_the_benchmarks_comparisons_shared_memory_and_fast_dds_defaults(tmp_path):
    """The former single-host environment (LOCALHOST, the built-in transports) and a participant with
    Fast DDS's defaults, built from a run's environment."""
    run = {'PATH': '/usr/bin', 'ROS_LOCALHOST_ONLY': '1', **local_dds_environment(tmp_path / 'run')}
    assert without_dds_settings(run) == {'PATH': '/usr/bin', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    shm = shared_memory_environment(tmp_path / 'shm')
    assert shm['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST' and 'ROS_STATIC_PEERS' not in shm
    assert open(shm['FASTDDS_DEFAULT_PROFILES_FILE']).read() == fastdds_profile()
