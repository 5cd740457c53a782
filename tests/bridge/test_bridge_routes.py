"""Pure route logic: names, keys, tokens (zenoh-bridge-ros2dds format), filters, rates, queue, config."""
from __future__ import annotations

import pytest

from piperack.bridge.routes import (
    BridgeConfig,
    DropQueue,
    QosKey,
    RateLimiter,
    TopicFilter,
    check_endpoint,
    max_frequency,
    parse_rate_limits,
    parse_route_token,
    parse_zenoh_to_ros,
    plugin_token,
    route_token,
    topic_to_key,
)
from piperack.core.config import ConfigError, build

ZID = 'a54fa8e81d5f4c2e3d439072b586b7ff'
JOINT_STATE_HASH = 'RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e'


def test_keys_follow_ros2_name_to_key_expr():
    assert topic_to_key('/', '/joint_states') == 'joint_states'
    assert topic_to_key('/', '/rover/odom') == 'rover/odom'
    assert topic_to_key('/robot1', '/rover/odom') == 'robot1/rover/odom'
    with pytest.raises(ValueError):
        topic_to_key('/', 'joint_states')
    with pytest.raises(ValueError):
        topic_to_key('robot1', '/joint_states')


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


def test_filter_is_a_full_name_match():
    f = TopicFilter.from_patterns(('/joint_states', '/rover/.*'), ('/rover/secret',))
    assert f.selects('/joint_states')
    assert not f.selects('/joint_states_raw')  # a search would accept it
    assert not f.selects('/x/joint_states')
    assert f.selects('/rover/odom')
    assert not f.selects('/rover/secret')
    alternation = TopicFilter.from_patterns(('/a|/b',), ())
    assert alternation.selects('/b') and not alternation.selects('/bc')


def test_rates_first_match_searched_like_pub_max_frequencies():
    limits = parse_rate_limits(('wrench=20', '.*=50.5'))
    assert max_frequency(limits, '/probe/wrench') == 20.0
    assert max_frequency(limits, '/joint_states') == 50.5
    assert max_frequency(parse_rate_limits(('^/odom$=5',)), '/rover/odom') is None
    for bad in ('/x', '=5', '/x=abc', '/x=0', '/x=-1', '([=5'):
        with pytest.raises(ValueError):
            parse_rate_limits((bad,))


def test_rate_limiter_admits_at_most_hz():
    limiter = RateLimiter(20.0)
    admitted = [t / 100 for t in range(100) if limiter.admit(t / 100)]  # 100 Hz for 1 s
    assert len(admitted) == 20
    assert all(b - a >= 0.05 - 1e-6 for a, b in zip(admitted, admitted[1:]))
    jittered = RateLimiter(20.0)
    times = [t / 100 + (0.004 if t % 2 else 0.0) for t in range(1000)]  # 100 Hz, 4 ms jitter, 10 s
    assert sum(jittered.admit(t) for t in times) in (200, 201)
    assert all(RateLimiter(None).admit(0.0) for _ in range(3))


def test_drop_queue_never_blocks_and_counts():
    q: DropQueue[int] = DropQueue(3)
    assert [q.put(i) for i in range(5)] == [True, True, True, False, False]
    assert q.dropped == 2 and len(q) == 3
    q.put_control('declare')
    assert q.get(0.0) == ('declare', None)  # control first, never dropped
    assert [q.get(0.0)[1] for _ in range(3)] == [0, 1, 2]
    assert q.get(0.01) == (None, None)


def test_endpoints():
    for good in ('tcp/127.0.0.1:7447', 'tcp/[::1]:7447', 'tls/host.example:7447', 'udp/10.0.0.1:1#iface=lo',
                 'unixsock-stream//tmp/z.sock'):
        assert check_endpoint(good) == good
    for bad in ('127.0.0.1:7447', 'tcp/127.0.0.1', 'tcp/127.0.0.1:', 'tcp/127.0.0.1:70000', 'tcpx/h:1',
                'tcp/127.0.0.1:0', 'tcp/:7447'):
        with pytest.raises(ValueError, match='malformed endpoint'):
            check_endpoint(bad)


def test_zenoh_to_ros_entries_need_a_type():
    assert parse_zenoh_to_ros('/cmd=std_msgs/msg/String') == ('/cmd', 'std_msgs/msg/String')
    for bad in ('/cmd', '/cmd=', 'cmd=std_msgs/msg/String', '/cmd=std_msgs/String'):
        with pytest.raises(ValueError):
            parse_zenoh_to_ros(bad)


@pytest.mark.parametrize('params, where', [
    ({'listen': ['tcp/127.0.0.1']}, 'bridge.listen[0]'),
    ({'connect': ['tcp/1.2.3.4:7447', 'udp/x']}, 'bridge.connect[1]'),
    ({'allow': ['/ok', '([']}, 'bridge.allow[1]'),
    ({'deny': ['*']}, 'bridge.deny[0]'),
    ({'max_frequencies': ['/x=fast']}, 'bridge.max_frequencies'),
    ({'zenoh_to_ros': ['/cmd']}, 'bridge.zenoh_to_ros[0]'),
    ({'mode': 'client'}, 'bridge.connect'),
    ({'mode': 'router'}, 'bridge.mode'),
    ({'namespace': 'robot1'}, 'bridge.namespace'),
    ({'queue_size': 0}, 'bridge.queue_size'),
    ({'alow': ['.*']}, 'bridge.alow'),
])
def test_config_errors_name_the_parameter(params, where):
    # type errors read "bridge.mode: ...", range errors (validate) "bridge: listen[0]: ..."
    with pytest.raises(ConfigError) as error:
        build(BridgeConfig, params, 'f.yaml: bridge')
    section, _, name = where.partition('.')
    assert f'f.yaml: {section}.{name}' in str(error.value) or f'f.yaml: {section}: {name}' in str(error.value)


def test_config_defaults_are_loopback_and_read_only():
    config = build(BridgeConfig, {}, 'f.yaml: bridge')
    assert config.listen == ('tcp/127.0.0.1:7447',) and config.connect == ()
    assert config.writes_topics == ()
    assert not config.topic_filter.selects('/rosout') and config.topic_filter.selects('/joint_states')


def test_shipped_parameter_file_holds_the_defaults():
    from piperack import resources
    from piperack.nodes.zenoh_bridge_node import load_config, params_files

    path = str(resources.config_path('zenoh_bridge.yaml'))
    assert params_files(['node', '--ros-args', '-p', 'x:=1', '--params-file', path]) == [path]
    assert load_config([path]) == BridgeConfig()
