"""Deployment description and the DDS environment it yields (pure; the multi-host test runs it for real)."""
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from piperack import resources
from piperack.core.config import ConfigError
from piperack.deploy.spec import dds_environment, load_deployment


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

