"""Liveliness tokens in the zenoh-bridge-ros2dds format (piperack.bridge.tokens)."""
from __future__ import annotations

import pytest

from piperack.bridge.tokens import QosKey, parse_route_token, plugin_token, route_token

ZID = 'a54fa8e81d5f4c2e3d439072b586b7ff'
JOINT_STATE_HASH = 'RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e'


def test_route_token_is_the_plugin_format_exactly():
    qos = QosKey('reliable', 'volatile', 'keep_last', 100, type_hash=JOINT_STATE_HASH)
    token = route_token('MP', ZID, 'robot1/joint_states', 'sensor_msgs/msg/JointState', qos)
    assert token == (f'@/{ZID}/@ros2_lv/MP/robot1§joint_states/sensor_msgs§msg§JointState/'
                     f':1:0:0,100:typehash={JOINT_STATE_HASH};')
    assert plugin_token(ZID) == f'@/{ZID}/@ros2_lv'
    parsed = parse_route_token(token)
    assert parsed is not None
    assert (parsed.kind, parsed.zid, parsed.key, parsed.ros_type) == (
        'MP', ZID, 'robot1/joint_states', 'sensor_msgs/msg/JointState')
    assert parsed.qos == qos


def test_qos_chunk_matches_the_plugin_unit_test_and_defaults():
    # zenoh-plugin-ros2dds liveliness_mgt.rs test_qos_key_expr: default QoS -> ":::", non keyless "K:::"
    assert QosKey(None, None, None).to_key_expr() == ':::'
    assert QosKey(None, None, None, keyless=False).to_key_expr() == 'K:::'
    assert QosKey('reliable', None, None).to_key_expr() == ':1::'
    assert QosKey(None, 'transient_local', None).to_key_expr() == '::1:'
    assert QosKey(None, None, 'keep_last', 3).to_key_expr() == ':::0,3'
    latched = QosKey('reliable', 'transient_local', 'keep_last', 1)
    assert QosKey.parse(latched.to_key_expr()) == latched
    for bad in ('::', ':7::', ':::0'):
        with pytest.raises(ValueError):
            QosKey.parse(bad)


def test_other_liveliness_tokens_are_not_routes():
    assert parse_route_token(plugin_token(ZID)) is None
    assert parse_route_token(f'@/{ZID}/@ros2_lv/SS/add§srv/example_interfaces§srv§AddTwoInts') is None
