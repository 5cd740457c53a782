"""Deployment description and the DDS environment it yields (pure; the multi-host test runs it for real)."""
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from piperack import resources
from piperack.core.config import ConfigError
from piperack.deploy.spec import LEASE_ANNOUNCEMENT_S, dds_environment, load_deployment, local_dds_environment


def test_netns_deployment_environment(tmp_path):
    d = load_deployment(resources.config_path('deployment_netns.yaml'))
    assert d.host_of('plant_node') == 'plant_host' and d.host_of('zenoh_bridge_node') == 'control_host'
    env = dds_environment(d, 'plant_host', tmp_path)
    assert env['ROS_STATIC_PEERS'] == '192.0.2.2' and env['ROS_DOMAIN_ID'] == '91'
    root = ET.parse(env['FASTRTPS_DEFAULT_PROFILES_FILE']).getroot()
    ns = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    assert [a.text for a in root.iterfind('.//f:interfaceWhiteList/f:address', ns)] == ['192.0.2.1']
    assert root.find('.//f:useBuiltinTransports', ns).text == 'false'  # no shared memory across hosts


@pytest.mark.parametrize('body, fragment', [
    ('domain_id: 500\n      hosts: {a: {address: 192.0.2.1}}', 'domain_id: must be in 0..101'),
    ('domain_id: 1\n      hosts: {a: {address: 192.0.2.300}}', "'192.0.2.300' is not an IPv4 address"),
    ('domain_id: 1\n      hosts: {a: {address: 192.0.2.1, nodes: [plant_nod]}}', "unknown node(s) ['plant_nod']"),
    ('domain_id: 1\n      hosts: {a: {address: 192.0.2.1, nodes: [mpc_node]}, '
     'b: {address: 192.0.2.2, nodes: [mpc_node]}}', 'mpc_node is already placed on a'),
    ('domain_id: 1\n      hosts: {a: {address: 192.0.2.1, port: 3}}', 'port: unknown key'),
])
def test_bad_deployment_is_a_clear_error(tmp_path, body, fragment):
    path = tmp_path / 'd.yaml'
    path.write_text(f'/**:\n  ros__parameters:\n    deployment:\n      {body}\n')
    with pytest.raises(ConfigError) as err:
        load_deployment(path)
    assert fragment in str(err.value) and str(path) in str(err.value)


def test_deploy_cli_env_and_errors(tmp_path):
    cfg = str(resources.config_path('deployment_netns.yaml'))
    out = subprocess.run([sys.executable, '-m', 'piperack.cli.main', 'deploy', 'env', cfg, 'control_host',
                          '--workdir', str(tmp_path)], capture_output=True, text=True, timeout=60, check=True)
    assert "export ROS_STATIC_PEERS=192.0.2.1" in out.stdout
    bad = subprocess.run([sys.executable, '-m', 'piperack.cli.main', 'deploy', 'env', cfg, 'nohost'],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "unknown host 'nohost'" in bad.stderr
    run = subprocess.run([sys.executable, '-m', 'piperack.cli.main', 'deploy', 'exec', cfg, 'plant_host',
                          '--workdir', str(tmp_path), '--', sys.executable, '-c',
                          'import os; print(os.environ["ROS_DOMAIN_ID"], os.environ["ROS_STATIC_PEERS"])'],
                         capture_output=True, text=True, timeout=60, check=True)
    assert run.stdout.split() == ['91', '192.0.2.2']


def _lease_announcement_s(profile_path) -> float:
    ns = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    period = ET.parse(profile_path).getroot().find('.//f:discovery_config/f:leaseAnnouncement', ns)
    return int(period.find('f:sec', ns).text) + int(period.find('f:nanosec', ns).text) * 1e-9


def test_every_profile_announces_its_participant_every_half_second(tmp_path):
    """Fast DDS's default period is 3 s; a late joiner found an earlier participant only at its next one."""
    d = load_deployment(resources.config_path('deployment_netns.yaml'))
    robot = dds_environment(d, 'plant_host', tmp_path / 'robot')
    local = local_dds_environment(tmp_path / 'local')
    for env in (robot, local):
        assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == env['FASTDDS_DEFAULT_PROFILES_FILE']
        assert _lease_announcement_s(env['FASTRTPS_DEFAULT_PROFILES_FILE']) == pytest.approx(LEASE_ANNOUNCEMENT_S)
    assert LEASE_ANNOUNCEMENT_S == 0.5
    root = ET.parse(local['FASTRTPS_DEFAULT_PROFILES_FILE']).getroot()
    ns = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    assert root.find('.//f:useBuiltinTransports', ns) is None   # one host: shared memory stays on
