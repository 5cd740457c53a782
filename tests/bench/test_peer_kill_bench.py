"""piperack.bench.peer_kill_bench: the two transports' environments (the measurement itself is the benchmark's)."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from piperack.bench.peer_kill_bench import TRANSPORTS, transport_env

NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'


@pytest.mark.parametrize('transport', TRANSPORTS)
def test_each_transport_names_a_profile_of_its_own(tmp_path, transport):
    env = transport_env(transport, tmp_path, 94)
    profile = ET.parse(env['FASTRTPS_DEFAULT_PROFILES_FILE']).getroot()
    assert env['FASTDDS_DEFAULT_PROFILES_FILE'] == env['FASTRTPS_DEFAULT_PROFILES_FILE']
    assert env['ROS_DOMAIN_ID'] == '94' and 'ROS_LOCALHOST_ONLY' not in env
    builtin_off = profile.find(f'.//{NS}useBuiltinTransports')
    if transport == 'udp':   # a run's environment, UDP on loopback alone: nothing that could map shared memory
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET' and env['ROS_STATIC_PEERS'] == '127.0.0.1'
        assert builtin_off is not None and builtin_off.text == 'false'
        assert [t.text for t in profile.iter(f'{NS}type')] == ['UDPv4']
        assert [a.text for a in profile.iter(f'{NS}address')] == ['127.0.0.1']
    else:                    # rmw's LOCALHOST range with the built-in transports (shared memory)
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST' and builtin_off is None
        assert 'ROS_STATIC_PEERS' not in env


def test_an_unknown_transport_is_refused(tmp_path):
    with pytest.raises(ValueError, match="'tcp'"):
        transport_env('tcp', tmp_path, 94)
